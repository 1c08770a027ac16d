"""Figures of a calibration: each record measured against simulated with its
residuals, the estimates with their intervals inside the bounds, and the
correlation matrix."""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["DISPLAY", "WINDOWS", "correlation_figure", "parameters_figure", "records_figure"]

# Channels drawn in these units: name -> (factor, label).
DISPLAY = {"x": (1e3, "x (mm)"), "v": (1e3, "v (mm/s)"), "p_A": (1e-5, "p_A (bar)"), "p_B": (1e-5, "p_B (bar)")}


def records_figure(result) -> Figure:
    """Per record (columns) and channel (row pairs): measured and simulated, then the residual.

    Parameters
    ----------
    result : CalibrationResult
        The calibration; its records' measured and simulated channels are drawn.
    """
    fits = result.records
    n_rows = 2 * max(len(fit.record.channels) for fit in fits)
    fig = Figure(figsize=(5 * len(fits) + 1, 1.8 * n_rows + 1), constrained_layout=True)
    axes = np.array(fig.subplots(n_rows, len(fits), squeeze=False))
    for column, fit in enumerate(fits):
        t = fit.record.t_s
        for row, channel in enumerate(fit.record.channels):
            factor, label = DISPLAY[channel]
            top, bottom = axes[2 * row, column], axes[2 * row + 1, column]
            top.plot(t, fit.record.measured[channel] * factor, lw=0.6, color="0.5", label="measured")
            top.plot(t, fit.simulated[channel] * factor, lw=1.0, label="simulated")
            top.set_ylabel(label)
            bottom.plot(t, fit.residual(channel) * factor, lw=0.6, color="C3")
            bottom.set_ylabel("residual")
            for ax in (top, bottom):
                ax.grid(alpha=0.3)
                _shade_windows(ax, fit.record, label=(row == 0 and ax is top))
        axes[0, column].set_title(f"{fit.record.name} ({fit.record.load_kg:g} kg)")
        axes[0, column].legend(fontsize=7, loc="upper right")
        axes[2 * len(fit.record.channels) - 1, column].set_xlabel("time (s)")
        for ax in axes[2 * len(fit.record.channels):, column]:
            ax.set_visible(False)
    return fig


# The windows left out of the fit, by where they come from: (attribute, colour, legend label).
WINDOWS = (("exclude_s", "0.6", "left out (exclude_s)"), ("cycles_s", "C1", "limit cycle found"),
           ("model_cycles_s", "C4", "the model's limit cycle"))


def _shade_windows(ax, record, label: bool):
    """Shade the record's windows left out of the fit, each kind in its colour."""
    for attribute, colour, text in WINDOWS:
        for index, (start, end) in enumerate(getattr(record, attribute)):
            ax.axvspan(start, end, color=colour, alpha=0.2, lw=0, label=text if label and index == 0 else None)


def parameters_figure(result) -> Figure:
    """Start, estimate and 95 % interval of each parameter, placed in its bounds (the fit space).

    Parameters
    ----------
    result : CalibrationResult
        The calibration; its names, scales, bounds, start, estimate, interval and flags are drawn.
    """
    from hydrosize.calibrate.fit import FitSpace

    space = FitSpace(result.names, result.lower, result.upper, np.array([s == "log" for s in result.scales]))
    fig = Figure(figsize=(8, 1 + 0.6 * len(result.names)), constrained_layout=True)
    ax = fig.subplots()
    rows = np.arange(len(result.names))[::-1]
    low, high = space.to_unit(result.interval_low), space.to_unit(result.interval_high)
    for row, k in zip(rows, range(len(result.names))):
        colour = "C3" if result.flags[k] else "C0"
        if np.isfinite(low[k]):
            ax.plot([low[k], high[k]], [row, row], color=colour, lw=3, alpha=0.6)
        ax.plot(space.to_unit(result.estimate)[k], row, "o", color=colour)
        ax.plot(space.to_unit(result.start)[k], row, "x", color="k")
    ax.set_yticks(rows, [f"{n} ({s})" for n, s in zip(result.names, result.scales)], fontsize=8)
    ax.axvline(0, color="k", lw=0.8)
    ax.axvline(1, color="k", lw=0.8)
    ax.set_xlim(-0.1, 1.1)
    ax.set_xlabel("position between the bounds, fit space (o estimate, x start, bar 95 % interval; red: flagged)")
    ax.grid(alpha=0.3)
    return fig


def correlation_figure(result) -> Figure:
    """The estimates' correlation matrix, each entry written in.

    Parameters
    ----------
    result : CalibrationResult
        The calibration; its correlation matrix and the spec's ``calibrate.max_correlation``.
    """
    fig = Figure(figsize=(2 + 0.9 * len(result.names), 1.5 + 0.8 * len(result.names)), constrained_layout=True)
    ax = fig.subplots()
    image = ax.imshow(np.nan_to_num(result.correlation), vmin=-1, vmax=1, cmap="RdBu_r")
    for (i, j), r in np.ndenumerate(result.correlation):
        ax.text(j, i, "-" if not np.isfinite(r) else f"{r:+.2f}", ha="center", va="center", fontsize=8)
    ticks = np.arange(len(result.names))
    ax.set_xticks(ticks, result.names, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(ticks, result.names, fontsize=8)
    fig.colorbar(image, ax=ax, label="correlation")
    ax.set_title(f"correlation of the estimates (flag above {result.spec.calibrate.max_correlation:g})")
    return fig
