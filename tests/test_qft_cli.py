"""`hydrosize qft-design`: the shipped thesis configs (exit 0, artefact
contents, figures), automatic designs checked independently, and bad input
(exit 2, one message naming the field or frequency, no file)."""
import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from conftest import CONFIGS
from hydrosize.cli import app
from hydrosize.qft import QftResult

runner = CliRunner()


def invoke(*args):
    result = runner.invoke(app, [str(a) for a in args])
    return result.exit_code, result.output + (result.stderr if result.stderr_bytes is not None else "")


def write(tmp_path, data, name="case.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if isinstance(data, dict) else data)
    return path


def all_datasets(group):
    found = []
    group.visititems(lambda name, obj: found.append(obj) if isinstance(obj, h5py.Dataset) else None)
    return found


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every shipped QFT config run once through the CLI."""
    folder = tmp_path_factory.mktemp("qft")
    out = {}
    for name in ("qft_table61_published", "qft_table62_published", "qft_table61_auto", "qft_table62_auto"):
        path = folder / name / "qft.h5"
        args = ["qft-design", CONFIGS / f"{name}.yaml", "--out", path] + (["--plot"] if name == "qft_table61_published" else [])
        code, text = invoke(*args)
        out[name] = (code, text, path)
    return out


@pytest.mark.long
@pytest.mark.parametrize("name", ["qft_table61_published", "qft_table62_published", "qft_table61_auto", "qft_table62_auto"])
def test_shipped_configs_write_a_self_describing_artefact(runs, name):
    code, text, path = runs[name]
    assert code == 0, text
    assert "all specs met:" in text
    with h5py.File(path) as f:
        assert f.attrs["kind"] == "qft_design"
        for attr in ("schema_version", "hydrosize_version", "created_utc", "spec_yaml", "spec_sha256", "all_specs_met"):
            assert attr in f.attrs, attr
        for group in ("specs", "templates", "bounds", "controller", "prefilter", "analysis", "analysis/table",
                      "controller/discrete", "prefilter/discrete", "analysis/sampled", "bounds/composite",
                      "bounds/robust_stability", "bounds/tracking"):
            assert group in f, group
        for key in ("gain", "zeros_rad_s", "poles_rad_s", "num", "den"):
            assert key in f["controller"] and key in f["prefilter"], key
        for ds in all_datasets(f):
            assert "units" in ds.attrs, ds.name
        assert f["analysis"].attrs["all_specs_met"] == f.attrs["continuous_specs_met"]
        # The root verdict is the controller that runs: the sampled one where the config samples.
        runs = f["analysis/sampled"].attrs["all_specs_met"] if "sampled" in f["analysis"] else f.attrs[
            "continuous_specs_met"]
        assert f.attrs["all_specs_met"] == runs
        k, j = f["bounds/composite/low_db"].shape[:2]
        assert k == f["design_frequency_rad_s"].shape[0] and j == f["bounds/phase_deg"].shape[0]
        # The stored discrete controller's sections give the response of its num/den.
        from scipy import signal
        d = f["controller/discrete"]
        z = np.exp(1j * np.linspace(0.01, 3.0, 20))
        _, h = signal.sosfreqz(d["sos"][()], worN=np.angle(z))
        assert np.allclose(h, np.polyval(d["num"][()], z) / np.polyval(d["den"][()], z), rtol=1e-6)
        from hydrosize.specs import CaseSpec, parse_yaml_text
        spec = CaseSpec.model_validate(parse_yaml_text(f.attrs["spec_yaml"], "artefact"))
        assert spec.to_yaml() == f.attrs["spec_yaml"]


@pytest.mark.long
@pytest.mark.parametrize("name", ["qft_table61_published", "qft_table62_auto"])
def test_a_written_design_reads_back_and_writes_the_same_artefact(runs, name, tmp_path):
    from hydrosize.artefacts import same_contents
    code, text, path = runs[name]
    assert code == 0, text
    back = QftResult.read(path)
    assert same_contents(path, back.write(tmp_path / "again.h5")) == []
    assert back.summary()[0] in text


@pytest.mark.long
def test_plot_writes_the_thesis_figures(runs):
    code, text, path = runs["qft_table61_published"]
    assert code == 0, text
    for suffix in ("templates", "tracking_time", "bounds", "loop", "closed_loop"):
        figure = path.parent / f"qft_{suffix}.png"
        assert figure.stat().st_size > 10_000, figure


def independent_check(config, controller, prefilter, levels=4):
    """numpy only: every vertex and a grid of the interval family, 3000 frequencies."""
    qft = yaml.safe_load(config.read_text())["qft"]
    coeffs = qft["family"]["numerator"] + qft["family"]["denominator"]
    axes = [np.linspace(c[0], c[1], levels) if isinstance(c, list) else np.array([c]) for c in coeffs]
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1).T
    w = np.geomspace(1e-3, 1e6, 3000)
    s = 1j * w
    c_num, c_den = controller.num_den()
    f_num, f_den = prefilter.num_den()
    C = np.polyval(c_num, s) / np.polyval(c_den, s)
    F = np.polyval(f_num, s) / np.polyval(f_den, s)
    peak, worst_track, worst_pole = 0.0, np.inf, -np.inf
    lo_db = -10 * np.log10(np.prod([1 + (w / p) ** 2 for p in qft["specs"]["tracking"]["lower"]["poles_rad_s"]], axis=0))
    up = qft["specs"]["tracking"]["upper"]
    hi_db = 20 * np.log10(np.abs(np.polyval(up["num"], s) / np.polyval(up["den"], s)))
    band = (w >= 0.37) & (w <= 7.5)
    for row in grid:
        num, den = row[:2], row[2:]
        L = C * np.polyval(num, s) / np.polyval(den, s)
        T = L / (1 + L)
        peak = max(peak, np.abs(T).max())
        ft = 20 * np.log10(np.abs(F * T))[band]
        worst_track = min(worst_track, np.min(np.minimum(hi_db[band] - ft, ft - lo_db[band])))
        char = np.polyadd(np.polymul(c_den, den), np.polymul(c_num, num))
        worst_pole = max(worst_pole, np.roots(char).real.max())
    return peak, worst_track, worst_pole


@pytest.mark.long
@pytest.mark.parametrize("family", ["61", "62"])
def test_automatic_designs_meet_every_spec_at_a_fraction_of_the_published_gain(runs, family):
    code, text, path = runs[f"qft_table{family}_auto"]
    assert code == 0, text
    auto = QftResult.read(path)
    published = QftResult.read(runs[f"qft_table{family}_published"][2])
    assert auto.analysis.all_specs_met, auto.analysis.table()
    for spec in ("closed_loop_stability", "robust_stability", "tracking"):
        assert auto.analysis.row(spec).met, spec
    peak, track, pole = independent_check(CONFIGS / f"qft_table{family}_auto.yaml", auto.controller, auto.prefilter)
    assert peak <= 1.6 and track >= 0 and pole < 0, (peak, track, pole)
    # The cost of feedback, the gain where sensor noise reaches the command (the automatic loop's
    # band, crossover to Nyquist): at least 15 dB below C1 and 25 dB below C2, for a design that
    # holds sampled at 1 kHz over the whole box (the published ones break stability when sampled).
    from hydrosize.qft.noise import noise_band_gain
    needed = 15.0 if family == "61" else 25.0
    band = auto.noise_band.band_rad_s
    assert noise_band_gain(published.controller.response, band).gain_db - auto.noise_band.gain_db >= needed
    assert auto.analysis.metrics.crossover_rad_s < published.analysis.metrics.crossover_rad_s


def dense_check(config, controller, prefilter, levels=20):
    """numpy and scipy only, none of hydrosize's analysis: a levels^p grid of the interval box
    on the band (tracking) and over 10^-2..10^5 rad/s (|T|), every grid plant's closed-loop
    poles, then a local worst-case search over the box and the frequency from the worst grid
    plant of each spec. Returns (max |T|, worst tracking margin dB, largest pole real part)."""
    from scipy import optimize
    qft = yaml.safe_load(config.read_text())["qft"]
    coeffs = qft["family"]["numerator"] + qft["family"]["denominator"]
    low = np.array([c[0] if isinstance(c, list) else c for c in coeffs], dtype=float)
    high = np.array([c[1] if isinstance(c, list) else c for c in coeffs], dtype=float)
    n_num = len(qft["family"]["numerator"])
    axes = [np.linspace(lo, hi, levels) if hi > lo else np.array([lo]) for lo, hi in zip(low, high)]
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1).T
    c_num, c_den = controller.num_den()
    f_num, f_den = prefilter.num_den()
    up = qft["specs"]["tracking"]["upper"]
    poles = qft["specs"]["tracking"]["lower"]["poles_rad_s"]

    def closed(rows, w):
        s = 1j * w
        N = np.stack([rows[:, k, None] * s ** (n_num - 1 - k) for k in range(n_num)]).sum(axis=0)
        D = np.stack([rows[:, n_num + k, None] * s ** (len(coeffs) - n_num - 1 - k)
                      for k in range(len(coeffs) - n_num)]).sum(axis=0)
        L = np.polyval(c_num, s) / np.polyval(c_den, s) * N / D
        return L / (1 + L)

    def track(rows, w):
        s = 1j * w
        ft = 20 * np.log10(np.abs(np.polyval(f_num, s) / np.polyval(f_den, s) * closed(rows, w)))
        hi = 20 * np.log10(np.abs(np.polyval(up["num"], s) / np.polyval(up["den"], s)))
        lo = -10 * np.log10(np.prod([1 + (w / p) ** 2 for p in poles], axis=0))
        return np.minimum(hi - ft, ft - lo)

    w_band, w_all = np.geomspace(0.37, 7.5, 120), np.geomspace(1e-2, 1e5, 400)
    peak, worst_track, at_peak, at_track = 0.0, np.inf, None, None
    for rows in np.array_split(grid, max(1, grid.shape[0] // 8000)):
        T = np.abs(closed(rows, w_all))
        i = np.unravel_index(np.argmax(T), T.shape)
        if T[i] > peak:
            peak, at_peak = float(T[i]), (rows[i[0]], w_all[i[1]])
        m = track(rows, w_band)
        i = np.unravel_index(np.argmin(m), m.shape)
        if m[i] < worst_track:
            worst_track, at_track = float(m[i]), (rows[i[0]], w_band[i[1]])
    free = high > low

    def search(value, start, w0, bounds_w):
        def f(z):
            q = low.copy()
            q[free] = np.clip(z[:-1], low[free], high[free])
            return value(q[None, :], np.array([np.clip(10 ** z[-1], *bounds_w)]))
        z0 = np.r_[start[free], np.log10(w0)]
        box = [(lo, hi) for lo, hi in zip(low[free], high[free])] + [tuple(np.log10(bounds_w))]
        return optimize.minimize(f, z0, method="L-BFGS-B", bounds=box).fun

    peak = max(peak, -search(lambda q, w: -np.abs(closed(q, w))[0, 0], *at_peak, (1e-2, 1e5)))
    worst_track = min(worst_track, search(lambda q, w: track(q, w)[0, 0], *at_track, (0.37, 7.5)))
    chars = np.array([np.polyadd(np.polymul(c_den, r[n_num:]), np.polymul(c_num, r[:n_num])) for r in grid[::7]])
    companion = np.zeros((chars.shape[0], chars.shape[1] - 1, chars.shape[1] - 1))
    companion[:, 0, :] = -chars[:, 1:] / chars[:, :1]
    companion[:, np.arange(1, chars.shape[1] - 1), np.arange(chars.shape[1] - 2)] = 1.0
    worst_pole = float(np.linalg.eigvals(companion).real.max())
    return peak, worst_track, worst_pole


@pytest.mark.long
@pytest.mark.parametrize("family", ["61", "62"])
def test_the_shipped_automatic_designs_pass_an_independent_dense_check_with_a_worst_case_search(runs, family):
    # Issue 15's acceptance: >= 20^4 plants over the box plus a worst-case search, on the continuous loop
    # (the sampled loop is checked by the stage on its plants and over the box).
    auto = QftResult.read(runs[f"qft_table{family}_auto"][2])
    peak, track, pole = dense_check(CONFIGS / f"qft_table{family}_auto.yaml", auto.controller, auto.prefilter)
    assert peak <= 1.6 * (1 + 1e-9) and track >= -1e-9 and pole < 0, (peak, track, pole)
    # The stage's own certified margins are never looser than what the grid and the search find.
    assert auto.analysis.row("tracking").worst_margin <= track + 1e-6
    assert auto.analysis.row("robust_stability").worst_margin <= 20 * np.log10(1.6 / peak) + 1e-6


def test_printed_thesis_tracking_spec_is_rejected_naming_the_frequency(tmp_path):
    data = yaml.safe_load((CONFIGS / "qft_table61_published.yaml").read_text())
    tracking = data["qft"]["specs"]["tracking"]
    tracking["lower"], tracking["upper"] = tracking["upper"], tracking["lower"]   # eqs. 6.16-6.17 as printed
    out = tmp_path / "qft.h5"
    code, text = invoke("qft-design", write(tmp_path, data), "--out", out)
    assert code == 2
    assert "qft.specs.tracking" in text and "infeasible" in text and "0.37 rad/s" in text
    assert "Traceback" not in text
    assert not out.exists() and not list(tmp_path.glob("*.h5*"))


@pytest.mark.parametrize("change, message", [
    (lambda q: q.update(colour=1), "unknown key"),
    (lambda q: q.pop("family"), "give exactly one of family"),
    (lambda q: q["specs"]["robust_stability"].update(max=-1), "robust_stability.max"),
    (lambda q: q["family"].update(numerator=[[0.5, 0.1], 1]), "low > high"),
    (lambda q: q.update(controller={"mode": "auto", "real_zeros": 4, "real_poles": 1, "integrators": 0}), "improper"),
    # Issue 30: |T(0)| = 1 with integral action, so a bound below 1 there was searched for a minute in vain.
    (lambda q: q["specs"]["robust_stability"].update(max=0.9) or q.update(
        controller={"mode": "auto", "integrators": 1, "real_zeros": 1, "real_poles": 1}),
     "qft.specs.robust_stability: its bound is 0.9 at 0 rad/s, below 1"),
    (lambda q: q.update(family_from="missing.h5", family=None) or q.pop("family"), "artefact not found"),
    # Issue 15: a zero denominator was a traceback, an improper plant was called stable, T_U = T_L wrote
    # a degenerate design with exit 0.
    (lambda q: q.update(family={"kind": "list", "plants": [{"num": [1.0], "den": [0.0, 0.0]}]}),
     "den: the leading coefficient must not be zero"),
    (lambda q: q.update(family={"kind": "list", "plants": [{"num": [1.0, 2.0, 3.0], "den": [1.0, 1.0]}]}),
     "improper: numerator degree 2 above the denominator's 1"),
    (lambda q: q["specs"]["tracking"].update(upper=q["specs"]["tracking"]["lower"]),
     "T_U and T_L are 0 dB apart at"),
    # Issue 15: a NaN interval bound was taken as a fixed coefficient ("all specs met: True", exit 0).
    (lambda q: q["family"].update(numerator=[[float("nan"), 0.41138], [0.0014723, 1.2564]]), "qft.family"),
    (lambda q: q["family"].update(denominator=[1, [3.56, float("inf")], [0.3638, 47.45]]), "qft.family"),
    # A leading coefficient whose interval holds zero: the plant's order drops inside the box.
    (lambda q: q["family"].update(denominator=[[-1, 1], [3.56, 14.39], [0.3638, 47.45]]),
     "leading denominator coefficient"),
    (lambda q: q.update(family={"kind": "parametric", "parameters": {"k": [1, 10]}, "numerator": ["k*b"],
                                "denominator": [1, 1]}), "unknown parameter 'b'"),
    (lambda q: q.update(family={"kind": "parametric", "parameters": {"k": [1, 10]}, "numerator": ["open('x')"],
                                "denominator": [1, 1]}), "only numbers, parameter names"),
])
def test_bad_qft_input_exits_2_with_one_message_and_no_file(tmp_path, change, message):
    data = yaml.safe_load((CONFIGS / "qft_table61_published.yaml").read_text())
    change(data["qft"])
    out = tmp_path / "qft.h5"
    code, text = invoke("qft-design", write(tmp_path, data), "--out", out)
    assert code == 2, text
    assert text.startswith("error: ") and message in text, text
    # One message (the runner shows it on both of its streams).
    assert "Warning" not in text and "Traceback" not in text and len(set(text.strip().splitlines())) == 1, text
    assert not out.exists()


def test_spec_without_qft_section_is_refused(tmp_path):
    out = tmp_path / "qft.h5"
    code, text = invoke("qft-design", write(tmp_path, "circuit: {configuration: 1}\n"), "--out", out)
    assert code == 2 and "no qft section" in text and not out.exists()


def test_default_output_is_runs_spec_stem_qft_h5(tmp_path, monkeypatch):
    data = yaml.safe_load((CONFIGS / "qft_table62_published.yaml").read_text())
    data["qft"].pop("discretise")
    data["qft"]["family"].update(analysis_edge_points=1, analysis_grid_points=1)
    spec = write(tmp_path, data, "mine.yaml")
    monkeypatch.chdir(tmp_path)
    code, text = invoke("qft-design", spec)
    assert code == 0, text
    assert (tmp_path / "runs" / "mine" / "qft.h5").is_file()


NOT_CONVERGING = """
name: nc
qft:
  family: {kind: list, plants: [{num: [1.0], den: [1.0, 1.0, 0.0]}, {num: [10.0], den: [1.0, 10.0, 0.0]}]}
  specs:
    robust_stability: {max: 1.05}
    sensitivity: {max: 0.05, frequency_max_rad_s: 50}
  controller: {mode: auto, integrators: 0, real_zeros: 1, real_poles: 1, max_rounds: 1, generations: 10}
  prefilter: {mode: given, gain: 1.0}
"""


def test_an_automatic_search_that_does_not_converge_says_so_and_exits_1(tmp_path):
    # Issue 15: it exited 0 and said nothing (search_converged=false only inside the file).
    spec = tmp_path / "nc.yaml"
    spec.write_text(NOT_CONVERGING)
    out = tmp_path / "qft.h5"
    code, text = invoke("qft-design", spec, "--out", out, "--quiet")
    assert code == 1 and "the automatic search did not converge in 1 rounds" in text
    with h5py.File(out) as f:
        assert not f["controller"].attrs["search_converged"]
