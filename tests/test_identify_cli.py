"""hydrosize identify on measured records: CSV/HDF5 in, the same family as in
memory, bad files rejected with exit 2 naming the problem, and the artefact."""
import h5py
import numpy as np
import pytest
import yaml
from scipy import signal as sps
from typer.testing import CliRunner

from hydrosize.cli import app
from hydrosize.identify.experiments import ExperimentRecord, write_record_csv
from hydrosize.identify import identify_records, read_family
from hydrosize.sim.signals import chirp
from hydrosize.specs import CaseSpec, IdentifyChirp

runner = CliRunner()
DT = 5e-3
T_S = np.arange(0, 70.0 + 1e-9, DT)
PLANTS = {"rig_a": ([0.41138, 1.2564], [1, 14.39, 47.45]), "rig_b": ([0.137649, 0.873781], [1, 8.48604, 32.9731]),
          "rig_c": ([0.05, 0.5], [1, 5.0, 10.0])}


def invoke(*args):
    result = runner.invoke(app, [str(a) for a in args])
    return result.exit_code, result.output + (result.stderr if result.stderr_bytes is not None else "")


def records():
    out = []
    for k, (name, (num, den)) in enumerate(PLANTS.items()):
        u = chirp(T_S, IdentifyChirp(amplitude_v=1.18 + 1.5 * k))
        y = sps.lsim((num, den), u, T_S)[1]
        y = y + 0.05 * np.sqrt(np.mean(y ** 2)) * np.random.default_rng(k).standard_normal(y.size)
        out.append(ExperimentRecord(name, T_S, u, y, source=f"{name}.csv"))
    return out


def write_spec(folder, files, columns=("t", "u", "v"), extra=""):
    lines = "\n".join(f"      - {{path: {f}}}" for f in files)
    text = (f"circuit: {{configuration: 1}}\noutput: {{directory: {folder / 'out'}}}\nidentify:\n  measured:\n"
            f"    time_column: {columns[0]}\n    input_column: {columns[1]}\n    output_column: {columns[2]}\n"
            f"    files:\n{lines}\n{extra}")
    path = folder / "rig.yaml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rig")
    recs = records()
    for r in recs:
        write_record_csv(folder / f"{r.name}.csv", r, columns=("time_s", "cmd_V", "vel_m_s"))
    spec = write_spec(folder, [f"{r.name}.csv" for r in recs], ("time_s", "cmd_V", "vel_m_s"))
    code, text = invoke("identify", spec, "--quiet")
    assert code == 0, text
    return folder, recs, spec, text


def test_csv_gives_the_same_family_as_in_memory(rig):
    folder, recs, spec, _ = rig
    settings = CaseSpec.model_validate(yaml.safe_load(spec.read_text())).identify
    in_memory = identify_records(recs, settings).family
    family = read_family(folder / "out" / "identify.h5")
    plants, names = family.transfer_functions(), family.case_names
    assert names == in_memory.case_names == list(PLANTS)
    for plant, num, den in zip(plants, in_memory.num, in_memory.den):
        np.testing.assert_allclose(np.squeeze(plant.num[0][0]), num, rtol=1e-5)
        np.testing.assert_allclose(np.squeeze(plant.den[0][0]), den, rtol=1e-5)
    # And the family is the plants that made the records.
    for (num, den), fitted_num, fitted_den in zip(PLANTS.values(), in_memory.num, in_memory.den):
        np.testing.assert_allclose(fitted_num, num, rtol=0.05)
        np.testing.assert_allclose(fitted_den, den, rtol=0.05)


def test_artefact_layout_units_and_ranges(rig):
    folder, recs, _, text = rig
    assert "rig_a" in text and "b1:" in text
    with h5py.File(folder / "out" / "identify.h5") as f:
        assert f.attrs["kind"] == "identification" and f.attrs["source"] == "measured"
        for attr in ("schema_version", "hydrosize_version", "created_utc", "spec_yaml", "spec_sha256"):
            assert attr in f.attrs
        case = f["cases/rig_a"]
        for name in ("t", "u", "v", "omega", "H", "coherence", "num", "den", "J", "tic", "random_error",
                     "coefficients/cramer_rao", "coefficients/insensitive", "flags"):
            assert name in case, name
        assert case["H"].dtype.kind == "c"
        assert f["family/num"].shape == (3, 2) and f["family/den"].shape == (3, 3)
        assert list(f["family/rig_b/den"][()]) == list(f["family/den"][1])
        num = f["family/num"][()]
        np.testing.assert_allclose(f["family/ranges/b1"][()], [num[:, 0].min(), num[:, 0].max()])
        np.testing.assert_allclose(f["family/ranges/a2"][()], [1, 1])
        missing = []
        f.visititems(lambda name, obj: missing.append(name) if isinstance(obj, h5py.Dataset)
                     and obj.dtype.kind != "O" and "units" not in obj.attrs else None)
        assert not missing, missing


def test_hdf5_records_are_read_too(tmp_path):
    rec = records()[0]
    with h5py.File(tmp_path / "rig_a.h5", "w") as f:
        g = f.create_group("run1")
        for name, data in (("t", rec.t_s), ("u", rec.u_v), ("v", rec.v_m_s)):
            g[name] = data
    spec = write_spec(tmp_path, ["rig_a.h5"], extra="")
    text = spec.read_text().replace("    files:", "    hdf5_group: run1\n    files:")
    spec.write_text(text)
    code, out = invoke("identify", spec, "--quiet", "--out", tmp_path / "h.h5")
    assert code == 0, out
    plants = read_family(tmp_path / "h.h5").transfer_functions()
    np.testing.assert_allclose(np.squeeze(plants[0].num[0][0]), PLANTS["rig_a"][0], rtol=0.05)


def _bad(tmp_path, kind):
    rec = records()[0]
    t, u, v = rec.t_s[:400].copy(), rec.u_v[:400], rec.v_m_s[:400].copy()
    header = "t,u,v"
    if kind == "missing":
        header = "t,u,velocity"
    elif kind == "backwards":
        t[200] = t[100]
    elif kind == "nan":
        v[300] = np.nan
    path = tmp_path / f"{kind}.csv"
    np.savetxt(path, np.column_stack([t, u, v]), delimiter=",", header=header, comments="")
    return path


@pytest.mark.parametrize("kind,message", [
    ("missing", "missing column(s) 'v'"), ("backwards", "not strictly increasing"), ("nan", "NaN")])
def test_bad_csv_is_rejected_with_exit_2_naming_file_and_problem(tmp_path, kind, message):
    path = _bad(tmp_path, kind)
    spec = write_spec(tmp_path, [path.name])
    code, out = invoke("identify", spec, "--quiet")
    assert code == 2
    assert out.startswith("error: ") and path.name in out and message in out, out
    assert "Traceback" not in out
    assert not (tmp_path / "out" / "identify.h5").exists()


def test_spec_without_identify_section_and_missing_file(tmp_path):
    plain = tmp_path / "plain.yaml"
    plain.write_text("circuit: {configuration: 1}\n")
    code, out = invoke("identify", plain)
    assert code == 2 and "no identify section" in out
    spec = write_spec(tmp_path, ["nowhere.csv"])
    code, out = invoke("identify", spec)
    assert code == 2 and "nowhere.csv" in out and "not found" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text("circuit: {configuration: 1}\nidentify: {band_rad_s: [7.5, 0.37]}\n")
    code, out = invoke("identify", bad)
    assert code == 2 and "band_rad_s" in out


def test_a_record_cut_before_its_chirp_covered_the_band_is_flagged_and_kept_out_of_the_family(tmp_path):
    # Issue 16: cut at 35 s the chirp has reached 2.6 rad/s of 0.37-7.5; the windows' leakage keeps the
    # coherence near 1 above that, and the fit of those points was b1 +207 %, a1 +140 %, unflagged.
    whole = records()[0]
    keep = whole.t_s <= 35.0
    cut = ExperimentRecord("cut", whole.t_s[keep], whole.u_v[keep], whole.v_m_s[keep], source="cut.csv")
    settings = CaseSpec.model_validate(yaml.safe_load(write_spec(tmp_path, ["cut.csv"]).read_text())).identify
    result = identify_records([records()[1], cut], settings)
    flags = dict(zip([c.name for c in result.cases], [c.flags for c in result.cases]))
    assert flags["rig_b"] == []
    assert any(f.startswith("band not excited: the input covered 0.37") and "of the band 0.37-7.5 rad/s" in f
               for f in flags["cut"]), flags["cut"]
    assert result.family.case_names == ["rig_b"]
    # The fit itself leaves out what the input did not excite.
    fitted = {c.name: c.fit for c in result.cases}["cut"]
    assert fitted.omega_rad_s.max() < 3.2


def test_a_record_in_milliseconds_stops_with_exit_2_and_says_so(tmp_path):
    r = records()[0]
    write_record_csv(tmp_path / "ms.csv", ExperimentRecord("ms", r.t_s * 1000, r.u_v, r.v_m_s, source="ms.csv"))
    code, text = invoke("identify", write_spec(tmp_path, ["ms.csv"]), "--quiet")
    assert code == 2 and "Traceback" not in text
    assert "sampled every 5 s" in text and "Is its time column in milliseconds?" in text
    assert not (tmp_path / "out" / "identify.h5").exists()


def test_an_infinite_value_and_an_uneven_step_are_named_with_their_row(tmp_path):
    r = records()[0]
    v = r.v_m_s.copy()
    v[7] = np.inf
    write_record_csv(tmp_path / "inf.csv", ExperimentRecord("inf", r.t_s, r.u_v, v, source="inf.csv"))
    code, text = invoke("identify", write_spec(tmp_path, ["inf.csv"]), "--quiet")
    assert code == 2 and "column 'v' has an infinite value at data row 8" in text
    t = r.t_s.copy()
    t[100:] += 0.002
    write_record_csv(tmp_path / "uneven.csv", ExperimentRecord("uneven", t, r.u_v, r.v_m_s, source="uneven.csv"))
    code, text = invoke("identify", write_spec(tmp_path, ["uneven.csv"]), "--quiet")
    assert code == 2 and "the step before sample 100 is 0.007 s, the record's is 0.005 s" in text


def test_a_one_directional_experiment_keeps_the_velocitys_sign_and_names_its_direction():
    # Issue 18: a chirp about a mean speed, from the far end of the stroke, its run-up left out.
    from hydrosize.identify import identify_plants
    from hydrosize.specs import CaseSpec

    section = {"loads_kg": [0], "amplitudes_v": [0.3], "asymmetric": None, "direction": "extension",
               "mean_speed_m_s": 0.03, "chirp": {"omega_min_rad_s": 1.0}, "band_rad_s": [1.0, 7.5], "workers": 1}
    result = identify_plants(CaseSpec.model_validate({"circuit": {"configuration": 1}, "identify": section}))
    case = result.cases[0]
    assert case.name == "m0kg_u0.3V_extension"
    record = case.record
    assert record.t_s[0] == pytest.approx(1.5)  # the run-up is not part of the record
    # 0.85 of the 0.5 m of travel at 0.03 m/s, from the 1.5 s of run-up on.
    assert record.t_s[-1] == pytest.approx(0.85 * 0.5 / 0.03, abs=1e-3)
    assert record.v_m_s.min() > 0 and record.v_m_s.mean() == pytest.approx(0.03, rel=0.25)
    # The command rides on the mean: 0.03 m/s x 31.67 cm^2 / 105 cm^3/s/V = 0.905 V, never reversed.
    assert record.u_v.min() > 0 and np.mean(record.u_v) == pytest.approx(0.905, rel=0.05)


@pytest.mark.parametrize("extra, message", [
    ("  amplitudes_v: [1.0]\n", "identify.amplitudes_v: 1 V would reverse the command of a one-directional"),
    ("  amplitudes_v: [0.3]\n  asymmetric: {amplitude_v: 2.68}\n", "identify.asymmetric: a one-directional"),
])
def test_bad_one_directional_sections_exit_2(tmp_path, extra, message):
    spec = tmp_path / "one_way.yaml"
    text = ("circuit: {configuration: 1}\nidentify:\n  loads_kg: [0]\n  direction: extension\n"
            "  mean_speed_m_s: 0.03\n" + extra)
    if "asymmetric" not in extra:
        text += "  asymmetric: null\n"
    spec.write_text(text)
    code, output = invoke("identify", spec)
    assert code == 2 and message in output and "Traceback" not in output, output
