"""The result of ``export-fmu``: the FMU's archive and the check it passed."""
from __future__ import annotations

import io
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from hydrosize.artefacts import StageResult, atomic_path
from hydrosize.errors import UserError

__all__ = ["CHANNELS", "CHECK_TOLERANCE", "FmuExport"]

#: The outputs the check compares, with their units.
CHANNELS = {"x": "m", "v": "m/s", "p_A": "Pa", "p_B": "Pa"}
#: The largest relative RMS difference from ``simulate`` the check passes (issue 31's bar).
CHECK_TOLERANCE = 1e-6


@dataclass(eq=False)
class FmuExport(StageResult):
    """An FMU of a case's circuit, and the check it passed before it was written.

    The check runs the FMU's own co-simulation (:class:`~hydrosize.fmu.runtime.CoSimulation`,
    what its ``doStep`` calls) a case's step at a time on the case's command, given with its
    rate, and compares it with ``simulate`` of the case.

    Attributes
    ----------
    t : ndarray
        The check's samples, s (the case's output rate).
    reference, cosimulated : dict
        Channel (:data:`CHANNELS`) -> ``simulate``'s and the co-simulation's series.
    relative_rms : dict
        Channel -> RMS of the difference over RMS of ``simulate``'s series.
    parameters : list of str
        The paths of the case's values the FMU takes as parameters.
    outputs : list of str
        The FMU's outputs.
    interface : list of str
        Every variable in value-reference order, ``"causality type name"``
        (:func:`~hydrosize.fmu.runtime.interface`).
    cosimulation_wall_time_s, simulate_wall_time_s : float
        The check's co-simulation and ``simulate``'s kernel, wall time, s.
    archive : bytes
        The FMU (a zip): what :meth:`write` writes.
    spec : CaseSpec
        The resolved case it was exported from.
    """

    KIND = "fmu"
    LAYOUT = ("hydrosize.fmu.artefact:fill_export", "hydrosize.fmu.artefact:read_export")
    FINITE = ("check/*",)
    FIGURES = {"": "hydrosize.fmu.plots:check_figure"}

    t: np.ndarray
    reference: dict
    cosimulated: dict
    relative_rms: dict
    parameters: list
    outputs: list
    interface: list
    cosimulation_wall_time_s: float = float("nan")
    simulate_wall_time_s: float = float("nan")
    archive: bytes = field(default=b"", repr=False)
    spec: Optional[object] = None

    @property
    def worst_relative_rms(self) -> float:
        """The largest of :attr:`relative_rms`."""
        return max(self.relative_rms.values())

    def summary(self) -> list:
        """Console lines: what the FMU holds, the check's verdict, the co-simulation's speed."""
        simulated = float(self.t[-1]) if self.t.size else 0.0
        worst = max(self.relative_rms, key=self.relative_rms.get)
        verdict = "passes" if self.worst_relative_rms <= CHECK_TOLERANCE else "FAILS"
        return [f"FMI 2.0 co-simulation FMU of configuration {self.spec.circuit.configuration}: 3 inputs, "
                f"{len(self.parameters)} parameters, {len(self.outputs)} outputs",
                f"check {verdict}: a step at a time it matches simulate to {self.worst_relative_rms:.2g} relative "
                f"RMS ({worst}; bar {CHECK_TOLERANCE:g})",
                f"co-simulated in process: {self.cosimulation_wall_time_s / simulated * 1e3:.3g} ms per simulated "
                f"second (simulate: {self.simulate_wall_time_s / simulated * 1e3:.3g})" if simulated else ""]

    def failures(self) -> list:
        """The check's channels over its bar, one line each."""
        return [f"export-fmu: the co-simulated {name} differs from simulate's by {value:.3g} relative RMS "
                f"(bar {CHECK_TOLERANCE:g})" for name, value in self.relative_rms.items() if value > CHECK_TOLERANCE]

    def metrics(self) -> dict:
        """The check's worst relative RMS and the co-simulation's time per simulated second."""
        simulated = float(self.t[-1]) if self.t.size else float("nan")
        return {"check_relative_rms": self.worst_relative_rms,
                "cosimulation_wall_s_per_simulated_s": self.cosimulation_wall_time_s / simulated}

    def write(self, path, extra_attrs=None) -> Path:
        """Write the FMU (:attr:`archive`) atomically and return its path.

        Parameters
        ----------
        path : path-like
            The FMU's path (``.fmu``).
        extra_attrs : dict, optional
            Not kept: an FMU has no place for them.
        """
        path = Path(path)
        with atomic_path(path) as tmp:
            tmp.write_bytes(self.archive)
        return path

    @classmethod
    def read(cls, path):
        """Read an FMU that ``export-fmu`` wrote back: its export artefact checked as every
        artefact is, the archive checked whole.

        Parameters
        ----------
        path : path-like
            The FMU.

        Raises
        ------
        UserError
            Missing file, not an FMU of hydrosize's, or a damaged one.
        """
        from hydrosize.fmu.slave import BUNDLE

        path = Path(path)
        if not path.is_file():
            raise UserError(f"{path}: no such file")
        archive = path.read_bytes()
        try:
            with zipfile.ZipFile(io.BytesIO(archive)) as fmu:
                damaged = fmu.testzip()
                names = set(fmu.namelist())
                bundle = f"resources/{BUNDLE.as_posix()}"
                if damaged is not None or "modelDescription.xml" not in names or bundle not in names:
                    raise UserError(f"{path}: {'member ' + damaged + ' is damaged' if damaged else 'no ' + bundle}; "
                                    "not an FMU export-fmu wrote, or a damaged one (export it again)")
                image = fmu.read(bundle)
        except (zipfile.BadZipFile, OSError) as error:
            raise UserError(f"{path}: not an FMU (a zip archive): {error}") from None
        with tempfile.TemporaryDirectory() as folder:
            inner = Path(folder) / "export.h5"
            inner.write_bytes(image)
            try:
                result = super().read(inner)
            except UserError as error:
                raise UserError(f"{path}: {str(error).replace(str(inner), BUNDLE.as_posix())}") from None
        result.archive = archive
        return result
