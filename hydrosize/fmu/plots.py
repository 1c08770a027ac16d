"""The export's figure: the FMU's co-simulation over ``simulate``'s run, and the difference."""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from hydrosize.fmu.result import CHANNELS, CHECK_TOLERANCE

__all__ = ["check_figure"]

_SCALE = {"x": (1e3, "mm"), "v": (1e3, "mm/s"), "p_A": (1e-5, "bar"), "p_B": (1e-5, "bar")}


def check_figure(result) -> Figure:
    """Position, velocity and chamber pressures as ``simulate`` ran them and as the FMU's
    co-simulation did (left), and their difference relative to the series' RMS (right), the
    check's bar drawn: a trace above it is a failed check.

    Parameters
    ----------
    result : FmuExport
    """
    fig = Figure(figsize=(11, 8), layout="constrained")
    axes = fig.subplots(len(CHANNELS), 2, sharex=True, squeeze=False)
    for row, name in enumerate(CHANNELS):
        scale, unit = _SCALE[name]
        left, right = axes[row]
        left.plot(result.t, result.reference[name] * scale, color="0.6", lw=2.5, label="simulate")
        left.plot(result.t, result.cosimulated[name] * scale, color="C0", lw=0.8, label="FMU, a step at a time")
        left.set_ylabel(f"{name}, {unit}")
        rms = float(np.sqrt(np.mean(result.reference[name] ** 2))) or 1.0
        difference = np.abs(result.cosimulated[name] - result.reference[name]) / rms
        passed = result.relative_rms[name] <= CHECK_TOLERANCE
        right.semilogy(result.t, np.maximum(difference, 1e-18), color="C2" if passed else "C3", lw=0.8)
        right.axhline(CHECK_TOLERANCE, color="C3", ls="--", lw=1, label=f"bar {CHECK_TOLERANCE:g} (RMS)")
        right.set_ylim(1e-18, 1.0)
        if not difference.any():
            right.text(0.5, 0.2, "identical at every sample", transform=right.transAxes, ha="center", fontsize=9)
        right.set_ylabel(f"|difference| / RMS of {name}")
        right.set_title(f"relative RMS {result.relative_rms[name]:.2g}: {'pass' if passed else 'FAIL'}",
                        fontsize=9, color="black" if passed else "C3")
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[0, 1].legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("t, s")
    axes[-1, 1].set_xlabel("t, s")
    fig.suptitle(f"FMU of configuration {result.spec.circuit.configuration}: its co-simulation against simulate")
    return fig
