"""The operating maps' figure: section 6.3's oscillation regions, one panel per circuit."""
from __future__ import annotations

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

__all__ = ["operating_maps_figure"]


def operating_maps_figure(maps) -> Figure:
    """Velocity-oscillation amplitude over load × velocity for each circuit,
    side by side, on one log colour scale; cells that oscillate or diverged are marked.

    Parameters
    ----------
    maps : list of hydrosize.opmap.OperatingMap

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(5.5 * len(maps), 4.5), constrained_layout=True)
    axes = fig.subplots(1, len(maps), squeeze=False)
    finite = np.concatenate([m.oscillation_m_s[np.isfinite(m.oscillation_m_s)].ravel() for m in maps])
    top = max(float(finite.max()) * 1e3 if finite.size else 1.0, 1e-2)
    norm = LogNorm(vmin=max(top * 1e-4, 1e-3), vmax=top)
    image = None
    for ax, m in zip(axes[0], maps):
        values = np.clip(m.oscillation_m_s * 1e3, norm.vmin, None)
        image = ax.imshow(values, origin="lower", aspect="auto", cmap="magma_r", norm=norm)
        for i in range(m.loads_kg.size):
            for j in range(m.velocities_m_s.size):
                if m.failed[i, j]:
                    label = "diverged"
                elif m.oscillates[i, j]:
                    label = f"{m.oscillation_m_s[i, j] * 1e3:.3g}\nosc."
                else:
                    label = f"{m.oscillation_m_s[i, j] * 1e3:.2g}"
                # White on the dark half of the scale (its geometric middle).
                ax.text(j, i, label, ha="center", va="center", fontsize=7,
                        color="white" if values[i, j] > norm.vmax ** 0.5 * norm.vmin ** 0.5 else "black")
        ax.set_xticks(range(m.velocities_m_s.size), [f"{v:+.3g}" for v in m.velocities_m_s])
        ax.set_yticks(range(m.loads_kg.size), [f"{w:g}" for w in m.loads_kg])
        ax.set_xlabel("reference velocity (m/s): − retract, + extend")
        ax.set_ylabel("attached mass (kg)")
        ax.set_title(f"{m.name}: configuration {m.configuration}")
    fig.colorbar(image, ax=list(axes[0]), label="velocity oscillation amplitude (mm/s)")
    return fig
