"""The closed loop's figure: figures 6.21-6.26 and 6.45-6.46 of the thesis."""
from __future__ import annotations

import matplotlib
from matplotlib.figure import Figure

__all__ = ["closed_loop_figure"]


def closed_loop_figure(result) -> Figure:
    """Desired against actual velocity, error, command and displacement, all
    loads overlaid, one column per reference step (smallest first, extension
    before retraction); the T_L/T_U envelope shaded.

    Parameters
    ----------
    result : hydrosize.closedloop.ClosedLoopResult

    Returns
    -------
    matplotlib.figure.Figure
    """
    references = sorted({run.reference_step_m_s for run in result.runs}, key=lambda r: (abs(r), -r))
    fig = Figure(figsize=(4.2 * len(references), 10), constrained_layout=True)
    axes = fig.subplots(4, len(references), sharex=True, squeeze=False)
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    loads = sorted({run.load_kg for run in result.runs})
    for column, reference in enumerate(references):
        ax_v, ax_e, ax_u, ax_x = axes[:, column]
        for run in (r for r in result.runs if r.reference_step_m_s == reference):
            colour = colours[loads.index(run.load_kg) % len(colours)]
            label = f"{run.load_kg:g} kg" + ("" if run.status == "ok" else " (diverged)")
            ax_v.plot(run.t, run.v, color=colour, lw=0.9, label=label)
            ax_e.plot(run.t, run.error, color=colour, lw=0.8)
            ax_u.plot(run.t, run.command, color=colour, lw=0.8)
            ax_x.plot(run.t, run.x, color=colour, lw=0.9)
            # The envelope and the desired step are the same at every load: draw them once.
            if run.lower is not None and run.load_kg == loads[0]:
                ax_v.fill_between(run.t, run.lower, run.upper, color="0.85", zorder=0, label="T_L–T_U")
            if run.load_kg == loads[0]:
                ax_v.plot(run.t, run.reference, "k--", lw=0.8, label="desired")
        ax_v.set_title(f"{'extension' if reference > 0 else 'retraction'}, {reference:+g} m/s")
        for ax in axes[:, column]:
            ax.grid(alpha=0.3)
        ax_x.set_xlabel("time (s)")
    axes[0, 0].set_ylabel("velocity (m/s)")
    axes[1, 0].set_ylabel("error (m/s)")
    axes[2, 0].set_ylabel("command (V)")
    axes[3, 0].set_ylabel("displacement (m)")
    axes[0, -1].legend(fontsize=7, loc="lower right")
    spec = result.spec
    fig.suptitle(f"{spec.name or 'case'}: configuration {spec.circuit.configuration}, closed loop at "
                 f"{result.sample_rate_hz:g} Hz")
    return fig
