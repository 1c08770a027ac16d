"""The operating map: steady points hold their reference, oscillating
points are the ones whose simulations oscillate, the maps' artefact reads
back and draws, and the CLI writes it."""
import h5py
import numpy as np
import pytest
from matplotlib.figure import Figure
from typer.testing import CliRunner

from conftest import CONFIGS
from hydrosize.artefacts import same_contents
from hydrosize.cli import app
from hydrosize.errors import UserError
from hydrosize.opmap import OperatingMaps, map_operating_points, operating_map, point_spec
from hydrosize.simulation import simulate
from hydrosize.specs import CaseSpec, load_case

runner = CliRunner()


@pytest.fixture(scope="module")
def cbv_map():
    return operating_map(load_case(CONFIGS / "cbv_high_load.yaml"), [41.0, 245.0], [-0.03, 0.015, 0.03],
                         settle_s=1.0, hold_s=1.5)


def _first_guess_cbv_spec():
    """The CBV circuit on the first guesses (parameter set first_guess_2025), which chatters."""
    data = load_case(CONFIGS / "cbv_high_load.yaml").spec.model_dump(exclude={"circuit", "load"})
    data.update(parameter_set="first_guess_2025", circuit={"configuration": 2}, load={"attached_mass_kg": 245})
    return CaseSpec.model_validate(data)


@pytest.fixture(scope="module")
def chattering_map():
    return operating_map(_first_guess_cbv_spec(), [41.0], [-0.03, 0.015], settle_s=1.0, hold_s=1.5)


def test_steady_points_hold_the_reference_velocity(cbv_map):
    steady = ~cbv_map.oscillates
    assert steady.sum() >= 3
    reference = np.broadcast_to(cbv_map.velocities_m_s, cbv_map.mean_velocity_m_s.shape)
    # Mass balance: the pump's flow sets the speed, less the cross-port leakage, which
    # the CBVs' holding pressure (3.9-4.7 MPa cracking) makes up to a tenth of it.
    ratio = cbv_map.mean_velocity_m_s[steady] / reference[steady]
    assert np.all((ratio > 0.88) & (ratio < 1.0)), ratio
    assert np.all(cbv_map.oscillation_m_s[steady] < 0.05 * np.abs(reference[steady]))


def test_flagged_points_are_the_ones_whose_velocity_oscillates(cbv_map, chattering_map):
    # The calibrated circuit holds every point (section 5.4.2: its baseline is near optimal);
    # on the first guesses it chatters at low extension speed.
    assert not cbv_map.oscillates.any()
    assert chattering_map.oscillates.any(), "the first-guess CBV circuit chatters at low extension speed"
    spec = _first_guess_cbv_spec()
    for i, j in zip(*np.nonzero(chattering_map.oscillates)):
        r = simulate(point_spec(spec, chattering_map.loads_kg[i], chattering_map.velocities_m_s[j], 1.0, 1.5))
        window = r.t >= 1.2
        v = r.v[window] - r.v[window].mean()
        crossings = np.count_nonzero(np.diff(np.sign(v)) != 0) / (r.t[window][-1] - r.t[window][0]) / 2
        assert crossings > 5, "an oscillation: more than 5 cycles a second about the mean"


def test_operating_map_cli_writes_artefact_and_figure(tmp_path):
    out = tmp_path / "map.h5"
    result = runner.invoke(app, ["operating-map", str(CONFIGS / "pocv_high_load.yaml"), "--loads", "0,245",
                                 "--velocities", "-0.03,0.03", "--out", str(out), "--plot", "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert out.with_suffix(".png").stat().st_size > 10_000
    with h5py.File(out) as f:
        assert f.attrs["kind"] == "operating_map"
        g = f["pocv_high_load"]
        assert g["oscillation_m_s"].shape == (2, 2) and g["oscillation_m_s"].attrs["units"] == "m/s"
        assert g.attrs["configuration"] == 1


@pytest.mark.parametrize("args, message", [
    (["--loads", "a,b"], "--loads 'a,b': expected comma-separated numbers"),
    (["--velocities", "0,0.03"], "--velocities non-zero"),
    (["--velocities", "0.5"], "beyond the pump's"),
])
def test_operating_map_bad_options_exit_2(tmp_path, args, message):
    out = tmp_path / "map.h5"
    result = runner.invoke(app, ["operating-map", str(CONFIGS / "pocv_high_load.yaml"), *args, "--out", str(out)])
    assert result.exit_code == 2 and message in result.output, result.output
    assert not out.exists()


@pytest.fixture(scope="module")
def two_maps():
    # The second circuit's name sorts first: the artefact keeps the given order.
    pocv = load_case(CONFIGS / "pocv_high_load.yaml")
    return map_operating_points([pocv, pocv.spec.model_copy(update={"name": "a_copy"})], [0.0], [-0.03, 0.03],
                                settle_s=0.3, hold_s=0.5)


def test_maps_carry_their_specs_and_summarise_where_they_oscillate(two_maps):
    assert [m.name for m in two_maps.maps] == ["pocv_high_load", "a_copy"]
    assert two_maps.maps[1].spec.name == "a_copy" and two_maps.maps[0].spec.circuit.configuration == 1
    assert two_maps.summary()[0].startswith("pocv_high_load (configuration 1): oscillates at ")
    assert len(two_maps.summary()) == 2


def test_the_maps_artefact_reads_back_and_writes_the_same_file(two_maps, tmp_path):
    first = two_maps.write(tmp_path / "a" / "operating_map.h5")
    back = OperatingMaps.read(first)
    assert type(back) is OperatingMaps
    assert same_contents(first, back.write(tmp_path / "b" / "operating_map.h5")) == []
    assert [m.name for m in back.maps] == ["pocv_high_load", "a_copy"]
    assert [m.spec for m in back.maps] == [m.spec for m in two_maps.maps]
    assert np.array_equal(back.maps[0].oscillation_m_s, two_maps.maps[0].oscillation_m_s, equal_nan=True)
    assert back.summary() == two_maps.summary()
    with h5py.File(first) as f:
        assert f.attrs["spec_yaml"].count("---\n") == 1  # one YAML document per circuit
    for name in back.figure_names():
        assert isinstance(back.plot(name), Figure)
    assert [p.name for p in back.save_figures(first)] == ["operating_map.png"]


def test_two_circuits_of_one_name_are_refused():
    case = load_case(CONFIGS / "pocv_high_load.yaml")
    with pytest.raises(UserError, match="two circuits are called 'pocv_high_load'"):
        map_operating_points([case, case], [0.0], [0.03])
