"""The verification's figures: the pass/fail map over the grid, and the worst runs."""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["map_figure", "worst_figure"]


def map_figure(result) -> Figure:
    """One panel per direction: envelope violation as a fraction of the settling tolerance,
    loads against speeds, each cell marked pass or FAIL (a diverged run in the scale's top colour, marked "diverged").

    Parameters
    ----------
    result : VerificationResult
        The grid's runs.
    """
    violation = result.grid("envelope_violation_m_s")
    speeds = np.asarray(result.speeds_m_s)
    tolerance = result.settling_band * speeds[None, None, :]
    ratio = violation / tolerance
    passed = result.passed
    fig = Figure(figsize=(4.5 * len(result.directions) + 1, 0.45 * len(result.loads_kg) + 2.5),
                 constrained_layout=True)
    axes = fig.subplots(1, len(result.directions), squeeze=False)[0]
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.patches import Rectangle

    finite = ratio[np.isfinite(ratio)]
    top = max(2.0, float(finite.max()) if finite.size else 2.0)
    # The scale turns at the limit (1: yellow), green below and red above however far the worst
    # cell is, so no failure is drawn green; a cell failing on another criterion is drawn just past it.
    shown = np.where(np.isfinite(ratio), ratio, top)
    shown = np.where(~passed & (shown <= 1.0), 1.0 + 0.15 * (top - 1.0), shown)
    norm = TwoSlopeNorm(vmin=0.0, vcenter=1.0, vmax=top)
    for i, (ax, direction) in enumerate(zip(axes, result.directions)):
        image = ax.imshow(shown[i], origin="lower", aspect="auto", cmap="RdYlGn_r", norm=norm)
        for j in range(len(result.loads_kg)):
            for k in range(len(speeds)):
                if not np.isfinite(ratio[i, j, k]):
                    label = "diverged"
                else:
                    label = ("pass" if passed[i, j, k] else "FAIL") + f"\n{1e3 * violation[i, j, k]:.2g} mm/s"
                ax.text(k, j, label, ha="center", va="center", fontsize=7)
                if not passed[i, j, k]:   # a failure framed, whatever its colour
                    ax.add_patch(Rectangle((k - 0.5, j - 0.5), 1, 1, fill=False, edgecolor="darkred",
                                           linewidth=2.5))
        ax.set_xticks(range(len(speeds)), [f"{s:g}" for s in speeds])
        ax.set_yticks(range(len(result.loads_kg)), [f"{m:g}" for m in result.loads_kg])
        ax.set_xlabel("reference step (m/s)")
        ax.set_title(f"{direction}: {int(passed[i].sum())} of {passed[i].size} pass")
    axes[0].set_ylabel("attached mass (kg)")
    fig.colorbar(image, ax=list(axes), label="envelope violation / tolerance (1: the limit)")
    spec = result.spec
    name = (spec.name if spec is not None else None) or "case"
    fig.suptitle(f"{name}: closed loop against the T_L/T_U envelope")
    return fig


def worst_figure(result) -> Figure:
    """The worst run of each direction: velocity against the envelope and the desired step, and the command.

    Parameters
    ----------
    result : VerificationResult
        The grid's runs.
    """
    fig = Figure(figsize=(5 * len(result.directions), 6), constrained_layout=True)
    axes = fig.subplots(2, len(result.directions), sharex=True, squeeze=False)
    ranked = result.worst_runs()
    for column, direction in enumerate(result.directions):
        ax_v, ax_u = axes[:, column]
        run = next(r for r in ranked if r.direction == direction)
        if run.lower is not None:
            ax_v.fill_between(run.t, run.lower, run.upper, color="0.85", label="T_L–T_U")
        ax_v.plot(run.t, run.reference, "k--", lw=0.8, label="desired")
        ax_v.plot(run.t, run.v, lw=1.0, label="velocity")
        ax_u.plot(run.t, run.command, lw=0.9)
        verdict = "diverged" if run.status != "ok" else ("pass" if run.metrics.get("inside_envelope") else "FAIL")
        ax_v.set_title(f"worst {direction}: {run.load_kg:g} kg, {run.reference_step_m_s:+g} m/s ({verdict})")
        ax_v.set_ylabel("velocity (m/s)")
        ax_u.set_ylabel("command (V)")
        ax_u.set_xlabel("time (s)")
        ax_v.legend(fontsize=7)
        for ax in (ax_v, ax_u):
            ax.grid(alpha=0.3)
    return fig
