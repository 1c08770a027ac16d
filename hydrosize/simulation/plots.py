"""Figures of a simulation: the traces of figures 5.5-5.12, quadrants shaded."""
from __future__ import annotations

from matplotlib.figure import Figure

__all__ = ["QUADRANT_COLOURS", "shade_quadrants", "simulation_figure"]

QUADRANT_COLOURS = {1: "#d9ead3", 2: "#fff2cc", 3: "#f4cccc", 4: "#cfe2f3"}


def shade_quadrants(ax, t, quadrant):
    """Background bands per operating quadrant (section 4).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes to shade.
    t : ndarray
        Time of each sample, s.
    quadrant : ndarray of int
        Operating quadrant per sample (1-4; 0, at rest, is not shaded).
    """
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or quadrant[i] != quadrant[start]:
            q = int(quadrant[start])
            if q in QUADRANT_COLOURS:
                ax.axvspan(t[start], t[i - 1], color=QUADRANT_COLOURS[q], lw=0, zorder=0)
            start = i


def simulation_figure(result, title: str = "") -> Figure:
    """Command, displacement, velocity, acceleration, jerk, pressures and
    valve areas against time (figures 5.5-5.12), quadrants shaded.

    Parameters
    ----------
    result : SimulationResult
        The run to plot (valves that never open are left out).
    title : str
        The top panel's title; empty: the case's name, configuration and
        attached mass (from ``result.spec``; without a spec, the configuration).
    """
    t = result.t
    fig = Figure(figsize=(9, 13), constrained_layout=True)
    axes = fig.subplots(7, 1, sharex=True)
    panels = [
        ("command (V)", [(result.u, "u", "-")]),
        ("displacement (m)", [(result.x, "x", "-")]),
        ("velocity (m/s)", [(result.v, "v", "-")]),
        ("acceleration (m/s²)", [(result.a, "a", "-")]),
        (f"jerk (m/s³), RMS {result.rms_jerk:.4g}", [(result.jerk, "jerk", "-")]),
        ("pressure (MPa)", [(result.p_A / 1e6, "actuator A", "-"), (result.p_B / 1e6, "actuator B", ":"),
                            (result.p_a / 1e6, "pump a", "-"), (result.p_b / 1e6, "pump b", ":")]),
        ("valve area (mm²)", [(area * 1e6, name, ":" if name.endswith("_b") or "_b_" in name else "-")
                              for name, area in result.valves.items() if area.max() > 0]),
    ]
    for ax, (label, lines) in zip(axes, panels):
        shade_quadrants(ax, t, result.quadrant)
        for values, name, style in lines:
            ax.plot(t, values, style, lw=0.9, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if len(lines) > 1:
            ax.legend(loc="upper right", fontsize=7, ncol=2)
    axes[-1].set_xlabel("time (s)")
    if not title and result.spec is not None:
        name = result.spec.name or "case"
        title = f"{name}: configuration {result.configuration}, {result.spec.load.attached_mass_kg:g} kg"
    axes[0].set_title((title + "; " if title else f"configuration {result.configuration}; ")
                      + "shading: quadrant 1 green, 2 yellow, 3 red, 4 blue")
    return fig
