"""The thesis rig calibrated: one test per finding of issue 14's table.

Each asserts the direction or range the thesis reports, or, where the
calibrated model still cannot reproduce it, what the model does (the
measured reason is in docs/model.md, "Calibration").
"""
import numpy as np
import pytest

from hydrosize import thesis_rig as rig
from hydrosize.circuits.components import pump_displacement_flow
from hydrosize.specs.parameter_sets import DEFAULT_PARAMETER_SET, PARAMETER_SETS, apply_parameter_set
from hydrosize.specs.case import CaseSpec


def test_configuration_2s_baseline_retracts_without_a_limit_cycle_and_did_not_before_calibration():
    assert rig.cbv_retraction_cycles().reproduced
    # The first guesses limit-cycle through every retraction lobe.
    before = rig.cbv_retraction_cycles("first_guess_2025")
    assert before.values["cycles"] > 50, before.line()


@pytest.mark.long
def test_configuration_2s_optimum_at_the_users_budget_is_not_the_baseline():
    # Section 5.4.2: the 4-parameter MNM ends 6 % below the baseline (100.1 against 106.68). A
    # characterisation test at the budget `hydrosize optimize configs/cbv_high_load.yaml` runs (15
    # local runs): the model's optimum is well below the baseline (ratio 0.41, both pilot ratios near
    # the box's floor of 0.5); with CBV dynamics too (docs/model.md, "Configuration 2's RMS jerk").
    found = rig.cbv_baseline_near_optimal()
    assert found.values["ratio"] < 0.8, "Section 5.4.2 reproduced: update docs/model.md and this test"


def test_figure_5_14s_optimum_beats_the_baseline_by_far_more_than_the_thesis_and_figure_5_16s_limit_cycles():
    # A characterisation test (docs/model.md, "Configuration 2's RMS jerk"). Section 5.4.2's
    # 4-parameter optimum at 245 kg is 6 % below the baseline (100.1 against 106.68); on the model
    # Fig. 5.14's set is below it too, the direction, but by about 30 %, near the model's own optimum.
    found = rig.cbv_published_optimum()
    assert not found.reproduced
    assert 0.6 < found.values["ratio"] < 0.8, found.line()
    # Fig. 5.16's low-load optimum puts CBV_B's screw at 1.2 turns, below the [1.5, 5] that section
    # 5.4.2 says low loads need (the bias force dominates): on the model it limit-cycles retracting.
    baseline = rig._simulate(2, 41)
    published = rig._simulate(2, 41, overrides=rig._circuit(rig.FIGURE_5_16_LOW_LOAD))
    assert rig._cycles(baseline) < 15 and rig._cycles(published) > 50
    assert published.rms_jerk > 10 * baseline.rms_jerk


@pytest.mark.parametrize("mass_kg", [41, 245])
def test_configuration_2s_rms_jerk_is_its_three_starts(mass_kg):
    # docs/model.md, "Configuration 2's RMS jerk": on the calibrated model almost all of the multistep's
    # squared jerk lies in the second after each of its three starts, where the line has pressurised
    # until the rod lets go and it rings at the ~30 Hz hydraulic mode; the 13 s of motion between
    # them add almost nothing. The windows are 3 s of the 19 s run: a jerk spread over the motion
    # would put ~16 % there.
    run = rig._simulate(2, mass_kg)
    assert rig.jerk_share_after_starts(run) > 0.9
    # Static friction above Coulomb (k_br = 1.5, a chosen value) makes half of it; without it the
    # starts still hold all of what is left.
    no_breakaway = rig._simulate(2, mass_kg, overrides={"circuit.friction.breakaway_ratio": 1.0})
    assert no_breakaway.rms_jerk < 0.6 * run.rms_jerk
    assert rig.jerk_share_after_starts(no_breakaway) > 0.9


@pytest.mark.parametrize("mass_kg", [41, 245])
def test_hysteretic_cbvs_add_jerk_in_the_motion_without_a_limit_cycle(mass_kg):
    # docs/model.md, "Configuration 2's RMS jerk": CBV poppets (100 Hz, damping 2) reseating 1 MPa
    # below cracking, the catalogue's bound, stick and slip while the rod moves: a quarter of the jerk
    # leaves the starts, and the baseline keeps clear of a retraction limit cycle. (The searches from
    # that baseline still end at 0.46-0.49 of it, against the thesis's 0.94: benchmarks/cbv_sweep.py.)
    dynamics = {"model": "second_order", "natural_frequency_hz": 100.0, "damping_ratio": 2.0,
                "pilot_time_constant_s": 0.0, "hysteresis_pa": 1e6}
    run = rig._simulate(2, mass_kg, overrides={f"circuit.{v}.dynamics": dynamics for v in ("cbv_a", "cbv_b")})
    assert 0.5 < rig.jerk_share_after_starts(run) < 0.85
    assert rig._cycles(run) <= 15
    assert rig.jerk_share_after_starts(rig._simulate(2, mass_kg)) > 0.99


def test_figure_5_6s_pilot_ratios_reduce_the_retraction_oscillations_but_by_less_than_the_thesis():
    # A characterisation test: the model does not reproduce this finding, and the test pins what it does.
    found = rig.pocv_pilot_ratio_cycles()
    before, after = found.values["before"], found.values["after"]
    # The direction holds; the size does not (thesis 17 -> 10, -41 %): docs/model.md.
    assert after < before
    assert after > 0.75 * before, found.line()


def test_no_poppet_dynamics_in_the_physical_range_gives_figure_5_6s_cut():
    # docs/model.md, "Valve dynamics": the corners of the sweep's range, both POCVs alike. A cut of
    # 30 % (the bar for 17 -> 10) would mean the model reproduces the row: update the docs.
    grid = {"natural_frequency_hz": (50.0, 300.0), "damping_ratio": (0.3, 2.0), "pilot_time_constant_s": (0.0, 0.01)}
    rows = rig.valve_dynamics_sweep(grid=grid, findings=("pocv_pilot_ratio_cycles",))
    assert len(rows) == 8
    for row in rows:
        found = row["pocv_pilot_ratio_cycles"]
        before, after = found.values["before"], found.values["after"]
        assert after < before and after > 0.7 * before, rig.dynamics_sweep_line(row)
        assert not found.reproduced


def test_hysteretic_pocvs_give_no_figure_5_6_cut_and_lose_the_zero_load_vibration():
    # docs/model.md, "Valve dynamics", "Hysteresis": a reseat 0.3 bar below cracking at the sweep's corners.
    # The 0 kg vibration holds static and with unhysteretic poppets; seal friction holds POCV_A still.
    grid = {"natural_frequency_hz": (50.0, 300.0), "damping_ratio": (0.7,), "pilot_time_constant_s": (0.0, 0.01),
            "hysteresis_pa": (3e4,)}
    rows = rig.valve_dynamics_sweep(grid=grid, findings=("pocv_pilot_ratio_cycles", "pocv_low_load_vibration"))
    assert len(rows) == 4
    for row in rows:
        cut = row["pocv_pilot_ratio_cycles"]
        assert cut.values["after"] > 0.7 * cut.values["before"], rig.dynamics_sweep_line(row)
        vibration = row["pocv_low_load_vibration"]
        assert vibration.values["cycles"][0] == 0 and not vibration.reproduced, rig.dynamics_sweep_line(row)
    unhysteretic = rig.pocv_low_load_vibration(overrides=rig.pocv_dynamics(100.0, 0.7, 0.0))
    assert unhysteretic.values["cycles"][0] > 20, unhysteretic.line()


def test_configuration_1s_jerk_at_41_kg_is_above_its_245_kg_value_where_the_thesis_has_it_below():
    # A characterisation test (docs/model.md, "What it reproduces"): the thesis has ~80-110 at 41 kg
    # against ~145-190 at 245 kg; the model's low-load vibration makes 41 kg's several times 245 kg's.
    found = rig.pocv_low_load_jerk()
    jerk = found.values["rms_jerk"]
    assert not found.reproduced
    assert jerk[41] > 2 * jerk[245], found.line()
    assert jerk[41] > rig.LOW_LOAD_JERK_FACTOR * rig.FIGURE_5_7_LOW_LOAD_RMS_JERK[1], found.line()
    assert jerk[41] == pytest.approx(rig._simulate(1, 41).rms_jerk)


def test_the_jets_flow_force_moves_no_open_pocv_row_and_softens_configuration_2s_starts_only():
    # docs/model.md, "Valve dynamics", "Flow forces": a sharp-edged jet over a seat of half the valves' flow
    # area, the strongest of the range. A POCV is shut or wide open (its drop while open ~0.02 bar).
    pocv_seat = {f"circuit.{v}.flow_force.seat_area_m2": 2.2e-5 for v in ("pocv_a", "pocv_b")}
    verdicts = {}
    for label, overrides in (("plain", {}), ("seated", pocv_seat)):
        passes, failed, found = rig._score("pocv_valve_rows", DEFAULT_PARAMETER_SET, overrides)
        verdicts[label] = (passes, failed, [(f.name, f.reproduced) for f in found])
    # The same rows reproduced (the 0 kg vibration) and the same failed, the identification not run.
    assert verdicts["seated"] == verdicts["plain"] and verdicts["plain"][:2] == (False, 5), verdicts
    cut = rig.pocv_pilot_ratio_cycles(overrides=pocv_seat)
    assert cut.values["after"] > 0.7 * cut.values["before"], cut.line()
    # The CBVs throttle tens of bar: the jet softens the baseline, whose jerk stays in the starts.
    cbv_seat = {f"circuit.{v}.flow_force.seat_area_m2": 1.94e-5 for v in ("cbv_a", "cbv_b")}
    plain, seated = rig._simulate(2, 245), rig._simulate(2, 245, overrides=cbv_seat)
    assert 0.6 * plain.rms_jerk < seated.rms_jerk < 0.9 * plain.rms_jerk
    assert rig.jerk_share_after_starts(seated) > 0.99
    # The dynamics sweep carries the flow force on its POCVs.
    assert rig.pocv_dynamics(100.0, 0.7, 0.0, seat_area_m2=2.2e-5)["circuit.pocv_b.flow_force.seat_area_m2"] == 2.2e-5
    assert not any("flow_force" in k for k in rig.pocv_dynamics(100.0, 0.7, 0.0))


def test_table_5_2s_set_halves_the_pocv_overlap_and_leaves_some_oscillation():
    # A characterisation test, as above (docs/model.md, "What it does not reproduce").
    found = rig.pocv_table52_overlap()
    overlap, cycles, jerk = found.values["overlap_s"], found.values["cycles"], found.values["rms_jerk"]
    assert overlap[1] < 0.6 * overlap[0]
    assert cycles[1] < cycles[0] and jerk[1] < 0.8 * jerk[0]
    assert cycles[1] > 0, "Fig. 5.9 reproduced: update docs/model.md and this test"


def test_configuration_1_vibrates_retracting_at_low_load_because_of_the_arms_weight():
    found = rig.pocv_low_load_vibration()
    assert found.reproduced and min(found.values["cycles"].values()) > 20, found.line()
    without_arm = rig.pocv_low_load_vibration(overrides={"load.arm_mass_kg": 0.0})
    assert without_arm.values["cycles"][0] == 0, without_arm.line()


def test_configuration_1_at_zero_load_drifts_towards_extension_as_the_chirp_speeds_up():
    found = rig.pocv_zero_load_drift()
    assert found.values["drift_m"] > 0.01, found.line()
    assert found.values["retracting_first_third"] > 0.1, found.line()
    # It still retracts in the last third (the thesis: not at all at high frequency), because neither
    # POCV switches: POCV_A is held open by the rod side's pressure and POCV_B stays shut, so no
    # valve dynamics can change it (docs/model.md, "Valve dynamics").
    assert found.values["retracting_last_third"] > 0.1, "Fig. 6.7 reproduced: update docs/model.md and this test"
    from hydrosize.simulation.run import simulate
    r = simulate(rig.case(1, 0, signal={"kind": "chirp", "amplitude_v": 1.18}))
    pocv_a, pocv_b = r.valves["pocv_a"], r.valves["pocv_b"]
    assert np.all(pocv_a > 0.0) and np.all(pocv_b == 0.0)


@pytest.mark.parametrize("configuration", [1, 2])
def test_the_identified_family_has_tables_6_1_and_6_2s_b1_and_slow_poles_but_not_every_coefficient(
        configuration, written):
    found = rig.identified_family(configuration)
    assert written == []  # the rig's chain runs in memory
    # The calibration's bar holds: b1 within 2x of the printed range, no uncancelled pole from 15 rad/s.
    low, high = rig.TABLE_B1_RANGE[configuration]
    b1 = np.array(found.values["b1"])
    assert b1.size == 12 and not found.values["fast"], found.line()
    assert np.all(b1 >= low / 2) and np.all(b1 <= 2 * high), found.line()
    # Issue 27's does not (a characterisation, docs/model.md "What it reproduces"): at 122 kg the
    # leakage and the arm's load put a pole at the origin (a0 and b0 near 0, which neither table
    # prints), and configuration 2's 1.18 V fits at 0 and 245 kg a pole-zero pair near 11 rad/s.
    assert not found.reproduced, "Tables 6.1/6.2 reproduced: update docs/model.md and this test"
    assert {"b0", "a0"} <= set(found.values["outside"]["m122kg_u2.68V"]), found.line()
    if configuration == 2:
        assert set(found.values["too_fast"]) == {"m0kg_u1.18V", "m245kg_u1.18V"}, found.line()


@pytest.mark.parametrize("flow_limit", [pump_displacement_flow, pump_displacement_flow.py_func])
def test_the_pump_flow_saturates_at_its_displacement(flow_limit):
    limit = 28e-6 * 1775 / 60
    assert flow_limit(10.0, 105e-6, 0.0, limit) == limit
    assert flow_limit(-10.0, 105e-6, 0.0, limit) == -limit
    assert flow_limit(2.0, 105e-6, 0.5, limit) == pytest.approx(105e-6 * 1.5)
    assert flow_limit(10.0, 105e-6, 0.0, np.inf) == pytest.approx(105e-5)


def test_a_full_command_runs_the_piston_at_the_displacement_limit():
    from hydrosize.simulation.run import simulate

    # A resisting load, so the pump drives the piston (at 0 kg the bias force p_c (A_a - A_b)
    # would pull it ahead of the pump, the cap side drawing on the charge line).
    spec = rig.case(1, 0, overrides={"circuit.pump.time_constant_s": 0.02, "load.law": "constant",
                                     "load.force_n": 5000.0},
                    signal={"kind": "square", "amplitude_v": 10.0, "period_s": 1.6, "start_s": 0.1,
                            "duration_s": 0.9})
    r = simulate(spec)
    limit = spec.circuit.pump.max_flow_m3_s
    steady = (r.t > 0.4) & (r.t < 0.85)
    assert rig.pump_flow_limit().reproduced
    # Q_pump is the port flow: the displacement flow less the cross-port leakage.
    leakage = spec.circuit.pump.leakage_m3_s_per_pa * (r.p_A - r.p_B)
    assert np.allclose(r.Q_pump[steady], limit - leakage[steady], rtol=1e-4)
    # That flow over the cap area is the piston's speed.
    assert np.mean(r.v[steady]) == pytest.approx(np.mean(r.Q_pump[steady]) / spec.circuit.actuator.cap_area_m2,
                                                 rel=0.01)


def test_a_parameter_set_fills_what_the_spec_leaves_out_and_the_spec_wins():
    old = PARAMETER_SETS["first_guess_2025"].values
    spec = CaseSpec.model_validate({"parameter_set": "first_guess_2025",
                                    "circuit": {"configuration": 2, "pump": {"time_constant_s": 0.5}}})
    assert spec.circuit.pump.time_constant_s == 0.5
    assert spec.circuit.lines.volume_a_m3 == old["circuit.lines.volume_a_m3"].value
    assert spec.load.arm_mass_kg == 0.0 and spec.circuit.pump.max_flow_m3_s == np.inf
    # The default set is what an unqualified spec gets: its values are the field defaults.
    plain = CaseSpec.model_validate({"circuit": {"configuration": 1}})
    assert plain.parameter_set == DEFAULT_PARAMETER_SET
    for path, item in PARAMETER_SETS[DEFAULT_PARAMETER_SET].values.items():
        node = plain
        for part in path.split("."):
            node = getattr(node, part)
        assert node == item.value, path
    # Every set names the same parameters, each with its evidence.
    names = {frozenset(s.values) for s in PARAMETER_SETS.values()}
    assert len(names) == 1
    assert all(v.evidence for s in PARAMETER_SETS.values() for v in s.values.values())
    # A resolved spec validates to itself.
    again = CaseSpec.model_validate(spec.model_dump())
    assert again == spec
    assert apply_parameter_set({"parameter_set": "nonsense"}) == {"parameter_set": "nonsense"}


def test_an_unknown_parameter_set_is_one_clear_message():
    with pytest.raises(ValueError, match="parameter_set"):
        CaseSpec.model_validate({"parameter_set": "thesis", "circuit": {"configuration": 1}})


def test_a_search_stage_takes_the_first_candidate_that_passes_and_says_where_it_differs(tmp_path):
    search = tmp_path / "search.yaml"
    search.write_text("""
start: first_guess_2025
stages:
  - name: line volumes
    finding: cbv_retraction_cycles
    grid:
      circuit.lines.volume_a_m3: [1.3e-4, 1.0e-3, 2.0e-3]
    tied: {circuit.lines.volume_b_m3: circuit.lines.volume_a_m3}
""")
    seen = []
    chosen, outcomes = rig.search(search, progress=seen.append)
    # 1.3e-4 m^3 limit-cycles, 1e-3 does not; 2e-3 is never tried.
    assert chosen == {"circuit.lines.volume_a_m3": 1.0e-3, "circuit.lines.volume_b_m3": 1.0e-3}
    assert [row[1] for row in outcomes[0].rows] == [False, True] and len(seen) == 2
    assert rig.shipped_differences(chosen) == []
    assert rig.shipped_differences({"circuit.pump.time_constant_s": 0.1}) == [
        "circuit.pump.time_constant_s: search 0.1, shipped 0.3"]


_STAGE = """  - name: {name}
    finding: pocv_valve_rows
    adopt: {adopt}
    first: {{}}
    fixed: {{circuit.pocv_a.dynamics.model: second_order}}
    grid:
      circuit.pocv_a.dynamics.natural_frequency_hz: [100.0, 50.0]
    tied: {{circuit.pocv_b.dynamics.natural_frequency_hz: circuit.pocv_a.dynamics.natural_frequency_hz}}
"""


def _valve_stage(adopt, before=""):
    return "start: first_guess_2025\nsweeps: 2\nstages:\n" + before + _STAGE.format(name="poppets", adopt=adopt)


@pytest.mark.parametrize("adopt, passing_hz, expected_hz", [
    ("passing", None, None),        # none passes: the valves as they stand, though 50 Hz is less bad
    ("least_bad", None, 50.0),
    ("passing", 50.0, 50.0),
])
def test_a_valve_stage_adopts_new_states_only_where_they_pass(tmp_path, monkeypatch, adopt, passing_hz,
                                                              expected_hz):
    calls = []

    def score(finding, start, overrides):
        calls.append(dict(overrides))
        hz = overrides.get("circuit.pocv_a.dynamics.natural_frequency_hz")
        badness = {None: 3, 100.0: 2, 50.0: 1}[hz]
        return hz is not None and hz == passing_hz, badness, []

    monkeypatch.setattr(rig, "_score", score)
    search = tmp_path / "search.yaml"
    search.write_text(_valve_stage(adopt))
    chosen, outcomes = rig.search(search, progress=lambda line: None)
    candidates = [row[0] for row in outcomes[0].rows]
    # The first candidate is the model as it stands; the grid's carry the fixed and the tied values.
    assert candidates[0] == {}
    assert candidates[1] == {"circuit.pocv_a.dynamics.model": "second_order",
                             "circuit.pocv_a.dynamics.natural_frequency_hz": 100.0,
                             "circuit.pocv_b.dynamics.natural_frequency_hz": 100.0}
    if expected_hz is None:
        assert chosen == {}
    else:
        assert chosen["circuit.pocv_a.dynamics.natural_frequency_hz"] == expected_hz
        assert chosen["circuit.pocv_b.dynamics.natural_frequency_hz"] == expected_hz
    # The second sweep chooses what the first did, its first candidate again the model without the stage's
    # own values (not the first sweep's choice held over), and every candidate is scored once.
    assert len(outcomes) == 2 and outcomes[1].chosen == outcomes[0].chosen
    assert outcomes[1].rows[0] == outcomes[0].rows[0] == ({}, False, 3)
    assert len(calls) == len({repr(sorted(c.items())) for c in calls})


@pytest.mark.parametrize("change, message", [
    (("adopt: passing", "adopt: best"), "poppets.*least_bad or passing"),
    (("    first: {}\n", ""), "poppets.*needs one"),
    (("[100.0, 50.0]", "[]"), "poppets.*non-empty"),
    (("circuit.pocv_b.dynamics.natural_frequency_hz: circuit.pocv_a.dynamics.natural_frequency_hz",
      "circuit.pocv_b.dynamics.damping_ratio: circuit.pocv_a.dynamics.damping_ratio"), "poppets.*neither in its grid"),
    (("finding: pocv_valve_rows", "finding: nonsense"), "poppets.*unknown finding"),
])
def test_a_stage_that_cannot_run_is_refused_by_name_before_any_runs(tmp_path, monkeypatch, change, message):
    monkeypatch.setattr(rig, "_score", lambda *args: pytest.fail("a stage ran"))
    search = tmp_path / "search.yaml"
    text = _valve_stage("passing", before=_STAGE.format(name="fine", adopt="passing"))
    bad_start = text.index("name: poppets")
    assert change[0] in text[bad_start:]
    # The bad stage comes second: it is refused before the good one runs.
    search.write_text(text[:bad_start] + text[bad_start:].replace(*change))
    with pytest.raises(ValueError, match=message):
        rig.search(search, progress=lambda line: None)


def test_the_shipped_set_is_compared_with_the_specs_defaults_where_it_gives_no_value():
    # thesis_rig_2026 keeps every valve static, the spec's default.
    assert rig.shipped_differences({"circuit.pocv_a.dynamics.model": "static",
                                    "circuit.cbv_b.dynamics.hysteresis_pa": 0.0}) == []
    assert rig.shipped_differences({"circuit.cbv_a.dynamics.model": "second_order"}) == [
        "circuit.cbv_a.dynamics.model: search second_order, shipped static"]
    assert rig.shipped_differences({"circuit.cbv_a.flow_force.seat_area_m2": 2e-5}) == [
        "circuit.cbv_a.flow_force.seat_area_m2: search 2e-05, shipped 0"]
    from hydrosize.specs.params import PathError

    with pytest.raises(PathError, match="circuit.cbv_a.nonsense"):
        rig.shipped_differences({"circuit.cbv_a.nonsense": 1.0})


def test_configuration_1s_case_leaves_out_the_cbv_values_a_search_holds():
    held = {"circuit.cbv_a.screw_turns": 3.0, "load.arm_mass_kg": 10.0}
    assert rig.case(1, 0, overrides=held).load.arm_mass_kg == 10.0
    assert rig.case(2, 0, overrides=held).circuit.cbv_a.screw_turns == 3.0


def test_a_parameter_set_applies_to_sections_given_as_objects_and_cannot_be_relabelled():
    from hydrosize.errors import UserError
    from hydrosize.specs.circuit import LoadSpec, PocvCircuitSpec, PumpSpec
    from hydrosize.sweep import SweepAxis, grid

    spec = CaseSpec(parameter_set="first_guess_2025", load=LoadSpec(),
                    circuit=PocvCircuitSpec(configuration=1, pump=PumpSpec(time_constant_s=0.5)))
    # What was set on the objects stays; what was left to the defaults follows the chosen set.
    assert spec.circuit.pump.time_constant_s == 0.5
    assert spec.circuit.lines.volume_a_m3 == 1.3e-4 and spec.load.arm_mass_kg == 0.0
    assert spec.circuit.pump.max_flow_m3_s == np.inf
    with pytest.raises(ValueError, match="frozen"):
        spec.parameter_set = "thesis_rig_2026"
    with pytest.raises(UserError, match="parameter_set"):
        grid(spec, [SweepAxis.parse("parameter_set=first_guess_2025,thesis_rig_2026")])
