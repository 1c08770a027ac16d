"""Case-spec defaults against the thesis's published numbers, the signals,
the jerk and quadrant metrics, and atomic artefact writes."""
import numpy as np
import pytest
import yaml

from conftest import SHARED, THESIS_TABLES, make_spec
from hydrosize.artefacts import atomic_path
from hydrosize.simulation import SimulationResult
from hydrosize.errors import UserError
from hydrosize.sim import metrics, signals
from hydrosize.simulation import simulate
from hydrosize.specs import ChirpSignal, MultistepSignal, parse_yaml_text

THESIS = THESIS_TABLES


def test_defaults_are_the_thesis_rig():
    rig = yaml.safe_load(THESIS.read_text())["rig"]
    baseline = yaml.safe_load(THESIS.read_text())["baseline"]
    c1 = make_spec(1).circuit
    c2 = make_spec(2).circuit
    load = make_spec(1).load
    assert c1.actuator.cap_area_m2 == rig["cap_area_m2"]
    assert c1.actuator.rod_side_area_m2 == rig["rod_side_area_m2"]
    assert c1.actuator.stroke_m == rig["stroke_m"]
    assert c1.charge_pressure_pa == rig["charge_pressure_pa"]
    assert c1.fluid.bulk_modulus_pa == rig["bulk_modulus_pa"]
    assert c1.fluid.density_kg_m3 == rig["oil_density_kg_m3"]
    assert c1.orifice.discharge_coefficient == rig["discharge_coefficient"]
    assert c1.actuator.equivalent_mass_kg == rig["equivalent_mass_kg"]
    assert load.coefficient_n_per_kg_m == rig["load_coefficient_n_per_kg_m"]
    assert c1.friction.viscous_n_s_per_m == rig["viscous_friction_n_s_m"]
    assert c1.friction.coulomb_pressure_coefficient_n_per_pa == rig["coulomb_pressure_coeff_n_per_pa"]
    assert c1.friction.preload_n == rig["preload_force_n"]
    assert c1.pump.flow_gain_m3_s_per_v == rig["pump_flow_gain_m3_s_per_v"]
    assert c1.pocv_a.max_area_m2 == rig["pocv_max_area_m2"]
    assert c2.cbv_a.max_area_m2 == pytest.approx(rig["cbv_max_area_m2"], rel=0.01)
    b1, b2 = baseline["configuration_1"], baseline["configuration_2"]
    assert (c1.pocv_a.pilot_ratio, c1.pocv_b.pilot_ratio) == (b1["pilot_ratio_a"], b1["pilot_ratio_b"])
    assert c1.pocv_a.cracking_pressure_pa == b1["cracking_pressure_a_pa"]
    assert (c2.cbv_a.pilot_ratio, c2.cbv_b.pilot_ratio) == (b2["pilot_ratio_a"], b2["pilot_ratio_b"])
    assert (c2.cbv_a.screw_turns, c2.cbv_b.screw_turns) == (b2["screw_turns_a"], b2["screw_turns_b"])


def test_cbv_cracking_pressures_match_section_5_2():
    c2 = make_spec(2).circuit
    assert c2.cbv_a.cracking_pressure_pa == pytest.approx(4.68e6, rel=0.01)   # 2 turns
    assert c2.cbv_b.cracking_pressure_pa == pytest.approx(3.86e6, rel=0.01)   # 1.5 turns
    # k (p_max - p_cr) = A_max with the published p_max (5.79 and 4.75 MPa).
    assert c2.cbv_a.max_area_m2 / c2.cbv_a.area_gain_m2_per_pa == pytest.approx(5.79e6 - 4.68e6, rel=0.01)
    assert c2.cbv_b.max_area_m2 / c2.cbv_b.area_gain_m2_per_pa == pytest.approx(4.75e6 - 3.86e6, rel=0.02)


def test_yaml_reads_engineering_notation_as_floats():
    data = parse_yaml_text("a: 1e5\nb: -2.5E-4\nc: 7\nd: 1.0e+5\n", "test")
    assert data == {"a": 1e5, "b": -2.5e-4, "c": 7, "d": 1e5}
    assert isinstance(data["a"], float)


def test_chirp_follows_eqs_6_10_and_6_11():
    spec = ChirpSignal(kind="chirp", noise_fraction=0.0)
    t = np.linspace(0, spec.duration_s, 700_001)
    omega = signals.chirp_frequency_rad_s(t, spec)
    assert omega[0] == pytest.approx(spec.omega_min_rad_s)
    assert omega[-1] == pytest.approx(spec.omega_max_rad_s)
    phase = signals.chirp_phase_rad(t, spec)
    assert np.allclose(np.gradient(phase, t)[1:-1], omega[1:-1], rtol=1e-5)
    u = signals.sample(spec, t)
    assert u[0] == pytest.approx(0, abs=1e-12) and u[-1] == pytest.approx(0, abs=1e-12)
    middle = (t > 0.3 * spec.duration_s) & (t < 0.6 * spec.duration_s)
    assert np.max(np.abs(u[middle])) == pytest.approx(spec.amplitude_v, rel=1e-3)


def test_chirp_noise_is_seeded_and_scaled():
    spec = ChirpSignal(kind="chirp", noise_fraction=0.1, noise_seed=3, fade_in_fraction=0, fade_out_fraction=0)
    t = np.linspace(0, spec.duration_s, 70_001)
    clean = ChirpSignal(kind="chirp", noise_fraction=0.0, fade_in_fraction=0, fade_out_fraction=0)
    noise = signals.sample(spec, t) - signals.sample(clean, t)
    assert np.sqrt(np.mean(noise ** 2)) == pytest.approx(0.1 * spec.amplitude_v, rel=0.05)
    assert np.array_equal(signals.sample(spec, t), signals.sample(spec, t))
    other = spec.model_copy(update={"noise_seed": 4})
    assert not np.allclose(signals.sample(other, t), signals.sample(spec, t))


def test_asymmetric_chirp_scales_each_half_wave():
    spec = ChirpSignal(kind="chirp", amplitude_v=2.68, negative_amplitude_v=2.28, noise_fraction=0.0)
    u = signals.sample(spec, np.linspace(0, 70, 200_001))
    assert u.max() == pytest.approx(2.68, rel=1e-3) and u.min() == pytest.approx(-2.28, rel=1e-3)


def test_multistep_polynomial_is_smooth_and_visits_its_levels():
    spec = MultistepSignal(kind="multistep", amplitude_v=2.0, levels=[0, 1, -0.5], hold_s=1.0, ramp_s=0.5)
    assert spec.duration_s == pytest.approx(4.0)
    t = np.linspace(0, spec.duration_s, 40_001)
    u = signals.sample(spec, t)
    assert u[t < 1.0].max() == 0 and np.allclose(u[(t > 1.5) & (t < 2.5)], 2.0)
    assert np.allclose(u[t > 3.0], -1.0)
    du = np.gradient(u, t)
    assert np.max(np.abs(np.diff(du))) < 1e-2        # no jumps in slope
    assert np.max(du) == pytest.approx(2.0 * 1.875 / 0.5, rel=1e-3)   # S'(1/2) = 15/8


def test_square_alternates_and_dead_band_compensation_adds_to_non_zero_commands():
    spec = make_spec(1, signal={"kind": "square", "amplitude_v": 1.0, "period_s": 2.0, "start_s": 0.5,
                                "duration_s": 4.5, "dead_band_compensation_v": 1.82}).signal
    t = np.array([0.0, 0.6, 1.6, 2.6, 3.6])
    assert np.allclose(signals.sample(spec, t), [0.0, 2.82, -2.82, 2.82, -2.82])


def test_csv_signal_is_interpolated_relative_to_the_spec(tmp_path):
    (tmp_path / "u.csv").write_text("t,u\n0,0\n1,2\n2,2\n")
    spec = make_spec(1, signal={"kind": "csv", "path": "u.csv", "offset_v": 0.5}).signal
    assert signals.duration_s(spec, tmp_path) == 2.0
    assert np.allclose(signals.sample(spec, [0.5, 1.5, 3.0], tmp_path), [1.5, 2.5, 2.5])
    (tmp_path / "bad.csv").write_text("t,u\n0,0\n0,1\n")
    bad = make_spec(1, signal={"kind": "csv", "path": "bad.csv"}).signal
    with pytest.raises(UserError, match="increase strictly"):
        signals.sample(bad, [0.0], tmp_path)


def test_jerk_differentiates_acceleration():
    rate = 1000.0
    t = np.arange(0, 2, 1 / rate)
    a = 3.0 * t ** 2
    assert np.allclose(metrics.jerk(a, rate, "none"), 6.0 * t, atol=1e-6)
    slow = np.sin(2 * np.pi * 1.0 * t)                # far below the 50 Hz cut-off
    j = metrics.jerk(slow, rate, "butterworth", 50.0, 2)
    inner = slice(200, -200)
    assert np.allclose(j[inner], 2 * np.pi * np.cos(2 * np.pi * t)[inner], rtol=0, atol=1e-2)
    noisy = slow + 0.01 * np.sin(2 * np.pi * 300 * t)  # filtered out above the cut-off
    assert metrics.rms(metrics.jerk(noisy, rate, "butterworth", 50.0, 2)[inner]) < 1.1 * metrics.rms(j[inner])


def test_quadrants_follow_section_4():
    v = np.array([0.1, 0.1, -0.1, -0.1, 0.0])
    load = np.array([5.0, -5.0, -5.0, 5.0, 5.0])
    assert list(metrics.quadrants(v, load, np.zeros(5), 1e-3)) == [1, 2, 3, 4, 0]
    # Without a load the hydraulic force decides.
    assert list(metrics.quadrants(v, np.zeros(5), load, 1e-3)) == [1, 2, 3, 4, 0]


def test_artefact_round_trip_and_atomic_write(tmp_path):
    spec = make_spec(1, signal={"kind": "step", "duration_s": 0.2})
    result = simulate(spec)
    path = result.write(tmp_path / "sim.h5")
    back = SimulationResult.read(path)
    assert np.array_equal(back.v, result.v) and back.rms_jerk == result.rms_jerk
    assert set(back.valves) == set(result.valves)
    target = tmp_path / "never.h5"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("interrupted")
    assert not target.exists() and list(tmp_path.glob(".never*")) == []


def test_reading_the_wrong_kind_of_artefact_says_so(tmp_path):
    import h5py
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f.attrs["kind"] = "optimization"
        f.attrs["schema_version"] = 1
    with pytest.raises(UserError, match="expected a 'simulation' artefact"):
        SimulationResult.read(tmp_path / "other.h5")


@pytest.mark.skipif(not (SHARED / "reference" / "thesis-tables.yaml").is_file(),
                    reason="shared/reference is not beside this checkout")
def test_the_vendored_thesis_tables_match_the_shared_reference():
    assert THESIS.read_bytes() == (SHARED / "reference" / "thesis-tables.yaml").read_bytes()


def test_the_cached_command_grid_is_the_sampled_signal_and_cannot_be_poisoned(tmp_path):
    # command_grid computes a grid once per signal and step (optimisers
    # simulate one command thousands of times) and hands out copies; a CSV
    # command is read afresh, so an edited file is seen.
    from hydrosize.simulation import command_grid
    spec = make_spec(1, 245.0, signal={"kind": "chirp", "amplitude_v": 1.0, "duration_s": 2.0})
    first, n_steps = command_grid(spec.signal, 1e-3)
    expected = signals.sample(spec.signal, np.arange(n_steps + 1) * 1e-3)
    np.testing.assert_array_equal(first, expected)
    first[:] = 0.0
    again, _ = command_grid(spec.signal, 1e-3)
    np.testing.assert_array_equal(again, expected)
    csv = tmp_path / "u.csv"
    csv.write_text("t,u\n0,0\n1,1\n")
    csv_spec = make_spec(1, 245.0, signal={"kind": "csv", "path": str(csv)})
    assert command_grid(csv_spec.signal, 1e-3)[0][-1] == pytest.approx(1.0)
    csv.write_text("t,u\n0,0\n1,2\n")
    assert command_grid(csv_spec.signal, 1e-3)[0][-1] == pytest.approx(2.0)


OLD_SYNTAX = """
circuit: {configuration: 1}
closed_loop:
  controller: {gain: 300, zeros_rad_s: [10], integrators: 1, form: time_constant}
  prefilter: {gain: 0.047594, zeros_rad_s: [44.66, 47.82], poles_rad_s: [7.495, 13.56], form: zpk}
  tracking_upper: {gain: 1, complex_poles: [[5.477, 1.0]]}
  dead_zone_compensation_v: 1.82
qft:
  family: {kind: list, plants: [{num: [1], den: [1, 1]}]}
  controller: {mode: given, form: normalised, gain: 5, zeros_rad_s: [2], integrators: 1}
  prefilter: {mode: given, form: roots, gain: 1}
"""

NEW_SYNTAX = """
circuit: {configuration: 1}
closed_loop:
  controller: {gain: 300, zeros_rad_s: [10], integrators: 1}
  prefilter: {form: roots, gain: 0.047594, zeros_rad_s: [44.66, 47.82], poles_rad_s: [7.495, 13.56]}
  tracking_upper: {gain: 1, complex_poles: [{wn_rad_s: 5.477, zeta: 1.0}]}
  dead_band_compensation_v: 1.82
qft:
  family: {kind: list, plants: [{num: [1], den: [1, 1]}]}
  controller: {mode: given, gain: 5, zeros_rad_s: [2], integrators: 1}
  prefilter: {mode: given, form: roots, gain: 1}
"""


def test_old_spec_keys_still_load_to_the_same_spec_with_one_warning_each(tmp_path):
    from typer.testing import CliRunner

    from hydrosize.cli import app
    from hydrosize.specs import SpecDeprecationWarning, load_case

    old, new = tmp_path / "old.yaml", tmp_path / "new.yaml"
    old.write_text(OLD_SYNTAX)
    new.write_text(NEW_SYNTAX)
    with pytest.warns(SpecDeprecationWarning) as caught:
        loaded = load_case(old)
    messages = sorted(str(w.message) for w in caught)
    assert len(messages) == 4 and all(m.startswith(f"{old}: ") for m in messages)
    assert any("form: zpk is deprecated; write form: roots" in m for m in messages)
    assert any("form: normalised is deprecated; write form: time_constant" in m for m in messages)
    assert any("complex_poles as [wn, zeta] lists is deprecated" in m for m in messages)
    assert any("dead_band_compensation_v" in m for m in messages)
    assert loaded.spec == load_case(new).spec
    result = CliRunner().invoke(app, ["validate", str(old)])
    assert result.exit_code == 0 and result.output.count("warning: ") == 4, result.output
    assert "Traceback" not in result.output


def test_one_transfer_function_syntax_gives_the_same_zpk_in_every_form():
    import numpy as np

    from hydrosize.specs import TransferFunctionSpec

    w = np.geomspace(0.1, 100, 7)
    roots = TransferFunctionSpec(form="roots", gain=2.0, zeros_rad_s=[4.0], poles_rad_s=[8.0])
    time_constant = TransferFunctionSpec(gain=1.0, zeros_rad_s=[4.0], poles_rad_s=[8.0])
    polynomial = TransferFunctionSpec(num=[2.0, 8.0], den=[1.0, 8.0])
    for spec in (roots, time_constant, polynomial):
        assert np.allclose(spec.to_zpk().response(w), 2 * (1j * w + 4) / (1j * w + 8))
        assert np.allclose(spec.magnitude(w), np.abs(2 * (1j * w + 4) / (1j * w + 8)))
    with pytest.raises(ValueError, match="either num and den, or gain"):
        TransferFunctionSpec(num=[1.0], den=[1.0, 1.0], gain=1.0)
    with pytest.raises(ValueError, match="gain is needed"):
        TransferFunctionSpec(zeros_rad_s=[1.0])


@pytest.mark.parametrize("section, message", [
    ("controller: {num: [1, 0], den: [1, 10]}", "zero at the origin"),
    ("prewarp_rad_s: 5000", "prewarp_rad_s: 5000 rad/s must be below the Nyquist"),
])
def test_a_closed_loop_filter_that_cannot_run_is_refused_in_the_spec(tmp_path, section, message):
    from hydrosize.errors import SpecError
    from hydrosize.specs import load_case

    path = tmp_path / "bad.yaml"
    path.write_text(f"circuit: {{configuration: 1}}\nclosed_loop:\n  {section}\n")
    with pytest.raises(SpecError, match=message):
        load_case(path)
