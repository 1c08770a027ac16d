"""One Markdown page per case: every stage's key numbers and figures, read
from the artefacts in ``runs/<case>/``."""
from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from hydrosize.artefacts import atomic_path


def _text(value):
    return value.decode() if isinstance(value, bytes) else str(value)


def _figures(folder: Path, prefix: str) -> list:
    return [f"![{p.stem}]({p.name})" for p in sorted(folder.glob(f"{prefix}*.png"))]


def _optimize(folder):
    with h5py.File(folder / "optimize.h5", "r") as f:
        names = [_text(n) for n in f["parameters/names"][()]]
        best, baseline = f["parameters/best"][()], f["parameters/baseline"][()]
        lines = [f"- {f.attrs['method']}: RMS jerk {f.attrs['baseline_objective']:.4g} → "
                 f"{f.attrs['best_objective']:.4g} m/s³ (ratio {f.attrs['best_objective'] / f.attrs['baseline_objective']:.3f}), "
                 f"{f.attrs['nfev']} evaluations in {f.attrs['wall_time_s']:.0f} s; {_text(f.attrs['message'])}"
                 + (" (**incomplete**)" if f.attrs["incomplete"] else ""),
                 "", "| parameter | baseline | optimised |", "|---|---|---|"]
        lines += [f"| `{n}` | {b:.4g} | {x:.4g} |" for n, b, x in zip(names, baseline, best)]
    return lines


def _identify(folder):
    with h5py.File(folder / "identify.h5", "r") as f:
        lines = ["| case | J | TIC | flagged |", "|---|---|---|---|"]
        for name, case in f["cases"].items():
            j = float(case["J"][()]) if "J" in case else np.nan
            tic = float(case["tic"][()]) if "tic" in case else np.nan
            lines.append(f"| {name} | {j:.3g} | {tic:.3g} | {'yes' if case.attrs.get('flagged') else 'no'} |")
        ranges = f["family/ranges"]
        lines += ["", "Family ranges: " + ", ".join(
            f"{name} {ranges[name][0]:.4g}…{ranges[name][1]:.4g}" for name in ranges)]
    return lines


def _qft(folder):
    with h5py.File(folder / "qft.h5", "r") as f:
        a = f["analysis"].attrs
        return [f"- all specs met: **{bool(f.attrs['all_specs_met'])}**; high-frequency gain {a['hf_gain_db']:.1f} dB; "
                f"crossover {a['crossover_rad_s']:.3g} rad/s; phase margin {a['phase_margin_deg']:.1f}°; "
                f"robust-stability peak {a['robust_stability_peak_db']:.2f} dB over {int(a['plants'])} plants"]


def _closed_loop(folder):
    keys = ("rise_time_s", "settling_time_s", "overshoot_pct", "steady_state_error_m_s", "saturation_time_s",
            "rms_jerk_m_s3", "inside_envelope")
    with h5py.File(folder / "closed_loop.h5", "r") as f:
        lines = ["| run | status | " + " | ".join(keys) + " |", "|" + "---|" * (len(keys) + 2)]
        for name, run in f["runs"].items():
            values = []
            for key in keys:
                value = run.attrs.get(key, np.nan)
                values.append(str(bool(value)) if key == "inside_envelope" and key in run.attrs else f"{float(value):.3g}")
            lines.append(f"| {name} | {_text(run.attrs['status'])} | " + " | ".join(values) + " |")
    return lines


STAGES = (("Valve sizing (optimize)", "optimize.h5", _optimize, "optimize"),
          ("Identification", "identify.h5", _identify, "identify"),
          ("QFT design", "qft.h5", _qft, "qft"),
          ("Closed loop", "closed_loop.h5", _closed_loop, "closed_loop"))


def write_report(folder, name: str) -> Path:
    """Write ``<folder>/report.md`` from the artefacts found there.

    Parameters
    ----------
    folder : path-like
        A case's artefact folder (``runs/<case>``).
    name : str
        The case's name, for the title.

    Returns
    -------
    Path
    """
    folder = Path(folder)
    lines = [f"# {name}", "", f"Artefacts in `{folder}`; figures beside them.", ""]
    found = 0
    for title, artefact, summarise, prefix in STAGES:
        if not (folder / artefact).is_file():
            continue
        found += 1
        lines += [f"## {title}", "", *summarise(folder), "", *_figures(folder, prefix), ""]
    if not found:
        from hydrosize.errors import UserError
        raise UserError(f"{folder}: no artefacts to report on; run the pipeline first")
    path = folder / "report.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines))
    return path
