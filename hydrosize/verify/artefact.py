"""The ``verify.h5`` layout (``kind="verification"``).

The ``closed_loop.h5`` layout of the grid's runs (``controller/``,
``prefilter/``, ``runs/``, ``metrics/``), and ``grid/``: the axes
``loads_kg``, ``speeds_m_s``, ``directions``, the attribute
``settling_band``, ``passed`` (int8) and one dataset per metric of
:data:`~hydrosize.verify.result.GRID_METRICS`, each ``(directions, loads,
speeds)``, NaN for a diverged run; ``worst_runs``, the run names worst first.
"""
from __future__ import annotations

import numpy as np

from hydrosize.artefacts import put_dataset, put_texts, texts
from hydrosize.closedloop.artefact import fill_closed_loop, read_closed_loop
from hydrosize.verify.result import GRID_METRICS, VerificationResult

__all__ = ["fill_verification", "read_verification"]


def fill_verification(f, result: VerificationResult):
    """The whole ``verify.h5`` layout.

    Parameters
    ----------
    f : h5py.File or h5py.Group
        The artefact open for writing, or a group of one (a ``codesign.h5`` chain's ``verify/``).
    result : VerificationResult
        The grid's runs.
    """
    fill_closed_loop(f, result.closed_loop)
    grid = f.create_group("grid")
    grid.attrs["description"] = "every array is (directions, loads, speeds)"
    grid.attrs["settling_band"] = float(result.settling_band)
    put_dataset(grid, "loads_kg", np.asarray(result.loads_kg, dtype=float), "kg")
    put_dataset(grid, "speeds_m_s", np.asarray(result.speeds_m_s, dtype=float), "m/s")
    put_texts(grid, "directions", result.directions)
    put_dataset(grid, "passed", result.passed.astype(np.int8), "1",
                meaning="1: inside the T_L/T_U envelope within the settling band, not diverged")
    for metric in GRID_METRICS:
        put_dataset(grid, metric, result.grid(metric), "as the name says")
    put_texts(grid, "worst_runs", [run.name for run in result.worst_runs()])


def read_verification(f, spec) -> VerificationResult:
    """Read ``verify.h5`` (opened and checked) back.

    Parameters
    ----------
    f : h5py.File or h5py.Group
        The ``verify.h5`` artefact open for reading, or a group holding its layout (a
        ``codesign.h5`` chain's ``verify/``).
    spec : CaseSpec
        The resolved spec the artefact stores.
    """
    grid = f["grid"]
    return VerificationResult(closed_loop=read_closed_loop(f, spec), loads_kg=[float(v) for v in grid["loads_kg"][()]],
                              speeds_m_s=[float(v) for v in grid["speeds_m_s"][()]],
                              directions=texts(grid["directions"]), settling_band=float(grid.attrs["settling_band"]),
                              spec=spec)
