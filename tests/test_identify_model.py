"""identify on the nonlinear model: the shipped configurations plan the thesis
grid, and a reduced grid runs end to end with every case fitted or flagged.
(The full 13-case grid of both configurations runs in
benchmarks/bench_identify.py: about a minute each, too long for the suite.)"""
import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import CONFIGS
from hydrosize.cli import app
from hydrosize.identify import read_family
from hydrosize.identify.experiments import plan
from hydrosize.specs import load_case

runner = CliRunner()


@pytest.mark.parametrize("name", ["pocv_high_load", "cbv_high_load"])
def test_shipped_configs_plan_the_thesis_grid(name):
    case = load_case(CONFIGS / f"{name}.yaml")
    planned = plan(case.spec)
    assert len(planned) == 13
    assert planned[0].name == "m0kg_u1.18V" and planned[-1].name == "m245kg_u+2.68-2.28V"
    masses = sorted({p.attached_mass_kg for p in planned})
    assert masses == [0, 122, 245, 368]
    chirp = planned[-1].spec.signal
    assert (chirp.amplitude_v, chirp.negative_amplitude_v, chirp.duration_s) == (2.68, 2.28, 70.0)
    assert (chirp.omega_min_rad_s, chirp.omega_max_rad_s, chirp.noise_fraction) == (0.376, 18.85, 0.10)
    assert planned[4].spec.load.attached_mass_kg == 122 and planned[4].spec.identify is None


@pytest.mark.parametrize("name,plot", [("pocv_high_load", True), ("cbv_high_load", False)])
def test_reduced_grid_end_to_end_on_the_model(tmp_path, name, plot):
    text = (CONFIGS / f"{name}.yaml").read_text()
    text = text.replace("loads_kg: [0, 122, 245, 368]", "loads_kg: [0, 368]").replace(
        "amplitudes_v: [1.18, 2.68, 4.18]", "amplitudes_v: [2.68]")
    spec = tmp_path / f"{name}.yaml"
    spec.write_text(text)
    out = tmp_path / "identify.h5"
    args = ["identify", str(spec), "--out", str(out), "--quiet", "--workers", "2"] + (["--plot"] if plot else [])
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    with h5py.File(out) as f:
        cases = list(f["cases"])
        assert len(cases) == 3
        for case in cases:
            g = f[f"cases/{case}"]
            fitted = np.isfinite(g["J"][()]) and g["J"][()] < 100
            assert fitted or g.attrs["flagged"], case
            assert g["coherence"][()].max() <= 1.0
            # The model is nearly linear in the band at these amplitudes.
            band = (g["omega"][()] >= 0.37) & (g["omega"][()] <= 7.5)
            assert np.median(g["coherence"][()][band]) > 0.9
            # The DC gain is near the pump's flow gain over the piston area (0.033 m/s/V).
            num, den = g["num"][()], g["den"][()]
            assert 0.02 < abs(np.polyval(num, 1j) / np.polyval(den, 1j)) < 0.06
    family = read_family(out)
    plants, names = family.transfer_functions(), family.case_names
    assert len(plants) == len(names) >= 1
    if plot:
        pngs = sorted(p.name for p in tmp_path.glob("*.png"))
        assert "identify_family.png" in pngs and "identify_time_check.png" in pngs
        assert "identify_all_cases.png" in pngs and sum(p.startswith("identify_bode_") for p in pngs) == 3
