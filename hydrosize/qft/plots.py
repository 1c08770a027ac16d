"""Figures of a QFT design (thesis figures 6.14-6.20), drawn from a
:class:`~hydrosize.qft.result.QftResult` as matplotlib Figures."""
from __future__ import annotations

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure


def _axes(rows=1, cols=1, size=(8, 5)):
    fig = Figure(figsize=size)
    return fig, fig.subplots(rows, cols, squeeze=False)


def _colours(count):
    return colormaps["viridis"].resampled(max(count, 2))


def _wrap(phase_deg):
    return np.where(phase_deg > 0, phase_deg - 360, phase_deg)


def into_nichols_window(phase_deg, reference_deg) -> np.ndarray:
    """``phase_deg`` shifted by the whole turns that bring ``reference_deg`` into (-360, 0]:
    a template moves as one, so it is never drawn detached from its own points.

    >>> into_nichols_window(np.array([-375.0, -365.0, -350.0]), -365.0).tolist()
    [-15.0, -5.0, 10.0]
    """
    turns = np.ceil(np.asarray(reference_deg, dtype=float) / 360.0)
    return np.asarray(phase_deg, dtype=float) - 360.0 * turns


def _draw_bounds(ax, bound, colours, label=True):
    phase = bound.phase_deg[0]
    for k, w in enumerate(bound.frequency_rad_s):
        for g in range(bound.low_db.shape[-1]):
            for side, edge in enumerate((bound.low_db[k, :, g], bound.high_db[k, :, g])):
                y = np.where(np.isfinite(edge), edge, np.nan)
                ax.plot(phase, y, color=colours(k), lw=1,
                        label=f"{w:.3g} rad/s" if (label and g == 0 and side == 1) else None)


def templates_figure(result) -> Figure:
    """The plant templates at the in-band design frequencies, nominal marked (figure 6.14)."""
    template = result.template
    w = template.frequency_rad_s
    in_band = result.tracking.applies(w) if result.tracking is not None else np.ones(w.size, bool)
    shown = np.flatnonzero(in_band)
    colours = _colours(shown.size)
    fig, ax = _axes()
    ax = ax[0, 0]
    nominal = template.nominal_index
    for j, k in enumerate(shown):
        # The stored phases may sit a turn away (Table 6.1's at 0.37 rad/s was drawn 360 deg off, detached).
        phase = into_nichols_window(template.phase_deg[k], template.phase_deg[k, nominal])
        ax.plot(phase, template.magnitude_db[k], ".", ms=3, color=colours(j), label=f"{w[k]:.3g} rad/s")
        ax.plot(phase[nominal], template.magnitude_db[k, nominal], "k+", ms=8)
    ax.set(xlabel="phase (deg)", ylabel="magnitude (dB)", title="Plant templates (+ nominal), cf. figure 6.14")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    return fig


def tracking_time_figure(result) -> Figure:
    """Step responses of the tracking bounds T_L and T_U (figure 6.15)."""
    a = result.analysis
    fig, ax = _axes()
    ax = ax[0, 0]
    if result.tracking is not None:
        ax.plot(a.time_s, a.step_upper, "r--", label="T_U step")
        ax.plot(a.time_s, a.step_lower, "b--", label="T_L step")
        ax.legend()
    ax.set(xlabel="time (s)", ylabel="output (-)", title="Tracking bounds in time, cf. figure 6.15")
    ax.grid(alpha=0.3)
    return fig


def bounds_figure(result) -> Figure:
    """The composite bounds at every design frequency (figure 6.16)."""
    composite = result.bounds.composite
    fig, ax = _axes(size=(9, 6))
    ax = ax[0, 0]
    _draw_bounds(ax, composite, _colours(composite.frequency_rad_s.size))
    ax.set(xlabel="nominal loop phase (deg)", ylabel="nominal loop magnitude (dB)", xlim=(-360, 0),
           title="Composite bounds at the design frequencies, cf. figure 6.16")
    ax.legend(fontsize=6, ncol=3)
    ax.grid(alpha=0.3)
    return fig


def loop_figure(result) -> Figure:
    """The nominal loop against the bounds without and with the controller (figures 6.17-6.18)."""
    composite = result.bounds.composite
    colours = _colours(composite.frequency_rad_s.size)
    grid = result.analysis.frequency_rad_s
    w = np.geomspace(grid[0], grid[-1], 600)
    family = result.analysis_family
    p0 = family.response(w)[family.nominal_index]
    at = result.template.frequency_rad_s
    fig, axes = _axes(1, 2, size=(14, 6))
    panels = ((axes[0, 0], p0, result.template.nominal, "without controller (P_0), cf. figure 6.17"),
              (axes[0, 1], p0 * result.controller.response(w), result.template.nominal * result.controller.response(at),
               "with the controller (L_0), cf. figure 6.18"))
    for ax, loop, at_design, title in panels:
        _draw_bounds(ax, composite, colours, label=False)
        ax.plot(_wrap(np.degrees(np.unwrap(np.angle(loop)))) % -360, 20 * np.log10(np.abs(loop)), "k.", ms=2)
        ax.plot(np.degrees(np.angle(at_design)) % -360, 20 * np.log10(np.abs(at_design)), "ro", ms=4,
                label="design frequencies")
        ax.set(xlabel="phase (deg)", ylabel="magnitude (dB)", xlim=(-360, 0), title=f"Nominal loop {title}")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return fig


def closed_loop_figure(result) -> Figure:
    """The family's closed-loop step and frequency envelopes against the tracking bounds (figures 6.19-6.20)."""
    a = result.analysis
    tracking = result.tracking
    fig, axes = _axes(1, 2, size=(14, 5))
    ax = axes[0, 0]
    if tracking is not None:
        ax.fill_between(a.time_s, a.step_min, a.step_max, color="0.7", label="family")
        ax.plot(a.time_s, a.step_upper, "r--", label="T_U")
        ax.plot(a.time_s, a.step_lower, "b--", label="T_L")
        ax.legend()
    ax.set(xlabel="time (s)", ylabel="output (-)", title="Closed-loop steps F T_i, cf. figure 6.19")
    ax.grid(alpha=0.3)
    ax = axes[0, 1]
    w = a.frequency_rad_s
    ax.fill_between(w, a.closed_loop_min_db, a.closed_loop_max_db, color="0.7", label="family |F T_i|")
    if tracking is not None:
        ax.semilogx(w, 20 * np.log10(tracking.upper(w)), "r--", label="T_U")
        ax.semilogx(w, 20 * np.log10(tracking.lower(w)), "b--", label="T_L")
        for edge in (tracking.frequency_min_rad_s, tracking.frequency_max_rad_s):
            ax.axvline(edge, color="k", lw=0.5)
    ax.set_xscale("log")
    ax.set(xlabel="frequency (rad/s)", ylabel="magnitude (dB)", ylim=(-80, 10),
           title="Closed-loop frequency envelope, cf. figure 6.20")
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    return fig


# Figure name (file suffix beside the artefact) -> how it is drawn.
FIGURES = {"templates": templates_figure, "tracking_time": tracking_time_figure, "bounds": bounds_figure,
           "loop": loop_figure, "closed_loop": closed_loop_figure}
