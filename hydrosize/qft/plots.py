"""QFT figures (thesis figures 6.14-6.20), matplotlib with the Agg backend,
imported only when ``--plot`` asks for them."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hydrosize.artefacts import atomic_path


def _figure(rows=1, cols=1, size=(8, 5)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(rows, cols, figsize=size, squeeze=False)


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def _wrap(phase_deg):
    return np.where(phase_deg > 0, phase_deg - 360, phase_deg)


def _draw_bounds(ax, bound, colours, label=True):
    phase = bound.phase_deg[0]
    for k, w in enumerate(bound.frequency_rad_s):
        for g in range(bound.low_db.shape[-1]):
            for side, edge in enumerate((bound.low_db[k, :, g], bound.high_db[k, :, g])):
                y = np.where(np.isfinite(edge), edge, np.nan)
                ax.plot(phase, y, color=colours(k), lw=1,
                        label=f"{w:.3g} rad/s" if (label and g == 0 and side == 1) else None)


def plot_qft(result, folder, stem: str = "qft") -> list:
    """Write the QFT figures beside the artefact.

    Parameters
    ----------
    result : QftResult
    folder : path-like
    stem : str
        File names are ``<stem>_templates.png`` etc.

    Returns
    -------
    list of Path
        templates, tracking bounds in time, composite bounds, nominal loop
        without/with the controller, closed-loop step and frequency envelopes.
    """
    import matplotlib.pyplot as plt

    folder = Path(folder)
    out = []
    band = result.tracking is not None
    in_band = (result.tracking.applies(result.template.frequency_rad_s) if band
               else np.ones(result.template.frequency_rad_s.size, bool))
    k_show = np.flatnonzero(in_band)
    colours = plt.get_cmap("viridis", max(k_show.size, 2))

    fig, ax = _figure()
    ax = ax[0, 0]
    for j, k in enumerate(k_show):
        ax.plot(result.template.phase_deg[k], result.template.magnitude_db[k], ".", ms=3, color=colours(j),
                label=f"{result.template.frequency_rad_s[k]:.3g} rad/s")
        ax.plot(result.template.phase_deg[k, result.template.nominal_index],
                result.template.magnitude_db[k, result.template.nominal_index], "k+", ms=8)
    ax.set(xlabel="phase (deg)", ylabel="magnitude (dB)", title="Plant templates (+ nominal), cf. figure 6.14")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    out.append(_save(fig, folder / f"{stem}_templates.png"))

    fig, ax = _figure()
    ax = ax[0, 0]
    a = result.analysis
    if band:
        ax.plot(a.time_s, a.step_upper, "r--", label="T_U step")
        ax.plot(a.time_s, a.step_lower, "b--", label="T_L step")
    ax.set(xlabel="time (s)", ylabel="output (-)", title="Tracking bounds in time, cf. figure 6.15")
    ax.legend()
    ax.grid(alpha=0.3)
    out.append(_save(fig, folder / f"{stem}_tracking_time.png"))

    comp = result.bounds.composite
    all_colours = plt.get_cmap("viridis", max(comp.frequency_rad_s.size, 2))
    fig, ax = _figure(size=(9, 6))
    ax = ax[0, 0]
    _draw_bounds(ax, comp, all_colours)
    ax.set(xlabel="nominal loop phase (deg)", ylabel="nominal loop magnitude (dB)", xlim=(-360, 0),
           title="Composite bounds at the design frequencies, cf. figure 6.16")
    ax.legend(fontsize=6, ncol=3)
    ax.grid(alpha=0.3)
    out.append(_save(fig, folder / f"{stem}_bounds.png"))

    fig, axes = _figure(1, 2, size=(14, 6))
    w = np.geomspace(result.analysis.frequency_rad_s[0], result.analysis.frequency_rad_s[-1], 600)
    p0 = result.analysis_family.response(w)[result.analysis_family.nominal_index]
    for ax, loop, title in ((axes[0, 0], p0, "without controller (P_0), cf. figure 6.17"),
                            (axes[0, 1], p0 * result.controller.response(w), "with the controller (L_0), cf. figure 6.18")):
        _draw_bounds(ax, comp, all_colours, label=False)
        ax.plot(_wrap(np.degrees(np.unwrap(np.angle(loop)))) % -360, 20 * np.log10(np.abs(loop)), "k.", ms=2)
        at = comp.frequency_rad_s
        l_at = (result.design_family.response(at)[result.design_family.nominal_index]
                * (result.controller.response(at) if "with" in title else 1))
        ax.plot(np.degrees(np.angle(l_at)) % -360, 20 * np.log10(np.abs(l_at)), "ro", ms=4, label="design frequencies")
        ax.set(xlabel="phase (deg)", ylabel="magnitude (dB)", xlim=(-360, 0), title=f"Nominal loop {title}")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    out.append(_save(fig, folder / f"{stem}_loop.png"))

    fig, axes = _figure(1, 2, size=(14, 5))
    ax = axes[0, 0]
    if a.step.size and band:
        ax.fill_between(a.time_s, a.step.min(axis=0), a.step.max(axis=0), color="0.7", label="family")
        ax.plot(a.time_s, a.step_upper, "r--", label="T_U")
        ax.plot(a.time_s, a.step_lower, "b--", label="T_L")
    ax.set(xlabel="time (s)", ylabel="output (-)", title="Closed-loop steps F T_i, cf. figure 6.19")
    ax.legend()
    ax.grid(alpha=0.3)
    ax = axes[0, 1]
    ax.fill_between(a.frequency_rad_s, a.closed_loop_db.min(axis=0), a.closed_loop_db.max(axis=0), color="0.7",
                    label="family |F T_i|")
    if band:
        tr = result.tracking
        ax.semilogx(a.frequency_rad_s, 20 * np.log10(tr.upper(a.frequency_rad_s)), "r--", label="T_U")
        ax.semilogx(a.frequency_rad_s, 20 * np.log10(tr.lower(a.frequency_rad_s)), "b--", label="T_L")
        for edge in (tr.frequency_min_rad_s, tr.frequency_max_rad_s):
            ax.axvline(edge, color="k", lw=0.5)
    ax.set_xscale("log")
    ax.set(xlabel="frequency (rad/s)", ylabel="magnitude (dB)", ylim=(-80, 10),
           title="Closed-loop frequency envelope, cf. figure 6.20")
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    out.append(_save(fig, folder / f"{stem}_closed_loop.png"))
    return out
