"""The operating maps: one :class:`OperatingMap` per circuit, and all of them
together as one artefact (:class:`OperatingMaps`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrosize.artefacts import StageResult

__all__ = ["OperatingMap", "OperatingMaps"]


@dataclass
class OperatingMap:
    """One circuit's map: arrays indexed ``[load, velocity]`` (SI units).

    Attributes
    ----------
    name : str
        The circuit's case name.
    configuration : int
    loads_kg, velocities_m_s : ndarray
        The grid; velocities positive extending, negative retracting.
    oscillation_m_s, rms_jerk_m_s3, mean_velocity_m_s : ndarray
        Over each point's holding window; NaN where it diverged.
    oscillation_fraction : float
        Threshold of :attr:`oscillates`, a fraction of ``|v_ref|``.
    failed : ndarray of bool
        Points whose simulation diverged.
    spec : CaseSpec
        The circuit's case spec (each point replaces its signal and load).
    """

    name: str
    configuration: int
    loads_kg: np.ndarray
    velocities_m_s: np.ndarray
    oscillation_m_s: np.ndarray
    rms_jerk_m_s3: np.ndarray
    mean_velocity_m_s: np.ndarray
    oscillation_fraction: float
    failed: np.ndarray
    spec: object

    @property
    def oscillates(self) -> np.ndarray:
        """True where the oscillation amplitude exceeds the fraction of |v_ref|."""
        return self.oscillation_m_s > self.oscillation_fraction * np.abs(self.velocities_m_s)[None, :]

    def summary(self) -> str:
        """``<name> (configuration c): oscillates at <points>``."""
        cells = [f"{self.loads_kg[i]:g} kg at {self.velocities_m_s[j]:+g} m/s"
                 for i, j in zip(*np.nonzero(self.oscillates))]
        return (f"{self.name} (configuration {self.configuration}): oscillates at "
                + (", ".join(cells) if cells else "no point of the grid"))


@dataclass(eq=False)
class OperatingMaps(StageResult):
    """Several circuits' maps over one grid: the ``operating-map`` command's result.

    Attributes
    ----------
    maps : list of OperatingMap
        One per circuit, each with its spec.
    """

    KIND = "operating_map"
    LAYOUT = ("hydrosize.opmap.artefact:fill_operating_maps", "hydrosize.opmap.artefact:read_operating_maps")

    maps: list

    def summary(self) -> list:
        """One line per circuit: where it oscillates."""
        return [m.summary() for m in self.maps]

    @classmethod
    def _read_spec(cls, f):
        # Each circuit's spec is in its own group, read with its map; the root holds them all.
        if "spec_yaml" not in f.attrs:
            raise KeyError("the root attribute spec_yaml is missing")
        return None

    def _spec_yaml(self) -> str:
        # One YAML document per circuit.
        return "---\n".join(m.spec.to_yaml() for m in self.maps)

    def _figure(self, name):
        from hydrosize.opmap.plots import operating_maps_figure
        return operating_maps_figure(self.maps)
