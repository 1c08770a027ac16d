"""The co-design's figure: each verify point's score in each chain."""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["comparison_figure"]


def comparison_figure(result) -> Figure:
    """One panel per direction: the score of every (load, speed) point, a bar per chain, an
    open bar where the run left the envelope.

    Parameters
    ----------
    result : CodesignResult
        The chains; the ``co-design`` chain's verify grid gives the panels and points.
    """
    grid = result.chain("co-design").verification
    fig = Figure(figsize=(max(6.0, 0.6 * len(grid.loads_kg) * len(grid.speeds_m_s) + 2), 3.2 * len(grid.directions)),
                 constrained_layout=True)
    axes = fig.subplots(len(grid.directions), 1, squeeze=False)[:, 0]
    width = 0.8 / len(result.chains)
    labels = [f"{m:g} kg\n{s:g} m/s" for m in grid.loads_kg for s in grid.speeds_m_s]
    x = np.arange(len(labels))
    for i, (ax, direction) in enumerate(zip(axes, grid.directions)):
        for c, chain in enumerate(result.chains):
            scores = chain.scores[i].ravel()
            passed = chain.verification.passed[i].ravel()
            colour = f"C{c}"
            # This direction's mean (the overall mean of both directions is in the summary).
            ax.bar(x + (c - (len(result.chains) - 1) / 2) * width, np.where(np.isfinite(scores), scores, 0), width,
                   color=[colour if p else "none" for p in passed], edgecolor=colour, label=f"{chain.name} "
                   f"({direction} mean {float(np.mean(scores)):.3g}, {int(passed.sum())} of {passed.size} inside)")
        ax.set_xticks(x, labels, fontsize=7)
        unit = result.objective_unit
        ax.set_ylabel(result.objective_label + ("" if unit in ("1", "-", "") else f" ({unit})")
                      + ", lower is better")
        ax.set_title(f"{direction} (open bars: outside the envelope)")
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=7)
    spec = result.spec
    fig.suptitle(f"{(spec.name if spec is not None else None) or 'case'}: co-design against the sequential chain")
    return fig
