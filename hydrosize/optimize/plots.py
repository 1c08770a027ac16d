"""Figures of a valve-sizing run: the objective at every restart (figures
5.3-5.4) and velocity, jerk and valve areas before and after (figures 5.5-5.16)."""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from hydrosize.simulation.plots import shade_quadrants

__all__ = ["before_after_figure", "history_figure"]


def history_figure(sized) -> Figure:
    """The best objective so far against evaluations, one line per
    local run (projection and line batches left out), and the baseline.

    Parameters
    ----------
    sized : ValveSizingResult
        The valve-sizing run.
    """
    result, baseline = sized.result, sized.baseline_objective
    fig = Figure(figsize=(9, 5), constrained_layout=True)
    ax = fig.subplots()
    searches = [run for run in result.local_runs if run.history.size]
    for number, run in enumerate(searches, start=1):
        evaluations = run.first_eval + np.arange(run.history.size) + 1
        ax.plot(evaluations, np.minimum.accumulate(run.history), lw=1.2,
                label=f"{run.kind} {number}: {run.history.min():.4g}")
    ax.axhline(baseline, color="k", ls=":", lw=1, label=f"baseline {baseline:.4g}")
    ax.set_xlabel("evaluation")
    label, unit = sized.objective[:2]
    ax.set_ylabel(f"{label}, best so far in the run ({unit.replace('^3', '³')})")
    objective = result.history_f
    finite = objective[np.isfinite(objective)]
    if finite.size:
        ax.set_ylim(finite.min() * 0.97, max(baseline, np.percentile(finite, 90)) * 1.05)
    ax.set_title(f"{result.method.upper()}: objective at every restart"
                 + (" (incomplete)" if result.incomplete else ""))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper right")
    return fig


def before_after_figure(sized) -> Figure:
    """Velocity (m/s), jerk (m/s^3) and the opening areas (mm^2) of the
    non-relief valves of the baseline and the optimised circuit, quadrants shaded.

    Parameters
    ----------
    sized : ValveSizingResult
        The valve-sizing run (a simulation that diverged leaves its column empty).
    """
    fig = Figure(figsize=(12, 9), constrained_layout=True)
    axes = fig.subplots(3, 2, sharex=True)
    for column, (name, simulation) in enumerate((("baseline", sized.baseline_simulation),
                                                 ("optimised", sized.optimised_simulation))):
        if simulation is None:
            axes[0, column].set_title(f"{name}: diverged")
            continue
        t = simulation.t
        for ax in axes[:, column]:
            shade_quadrants(ax, t, simulation.quadrant)
            ax.grid(alpha=0.3)
        axes[0, column].plot(t, simulation.v, lw=0.9)
        axes[0, column].set_title(f"{name}: RMS jerk {simulation.rms_jerk:.4g} m/s³")
        axes[1, column].plot(t, simulation.jerk, lw=0.7)
        for valve, area in simulation.valves.items():
            if area.max() > 0 and not valve.startswith("relief"):
                axes[2, column].plot(t, area * 1e6, lw=0.9, label=valve)
        axes[2, column].legend(fontsize=7, ncol=2, loc="upper right")
        axes[2, column].set_xlabel("time (s)")
    axes[0, 0].set_ylabel("velocity (m/s)")
    axes[1, 0].set_ylabel("jerk (m/s³)")
    axes[2, 0].set_ylabel("valve area (mm²)")
    return fig
