"""The ``closed_loop`` section: the sampled controller on the nonlinear circuit (sections 6.3, 6.6)."""
from __future__ import annotations

import math
import warnings
from typing import Annotated, Literal, Optional

from pydantic import Field, model_validator

from hydrosize.specs.base import Section, SpecDeprecationWarning, WorkerCount
from hydrosize.specs.transfer_function import ProperTransferFunctionSpec, TransferFunctionSpec

__all__ = ["ClosedLoopSpec", "RetractionPair"]



def _thesis_tracking_lower():
    # Eq. 6.17's product, which is the lower bound (model-notes.md: the printed names are swapped).
    return TransferFunctionSpec(gain=1.0, poles_rad_s=[15, 3, 4, 5, 60, 20000])


def _thesis_tracking_upper():
    # Eq. 6.16: 1/(s^2/30 + 10.95 s/30 + 1), a pair at omega_n = sqrt(30), zeta = 10.95/(2 sqrt(30)).
    return TransferFunctionSpec(gain=1.0, complex_poles=[{"wn_rad_s": 30 ** 0.5, "zeta": 10.95 / (2 * 30 ** 0.5)}])


class RetractionPair(Section):
    """The controller and prefilter in force where the reference is negative (issue 18: a
    loop scheduled by direction); the section's own pair is then in force where it is positive."""

    controller: Optional[ProperTransferFunctionSpec] = Field(None, description="C(s) for retraction, V per m/s of error.")
    prefilter: Optional[ProperTransferFunctionSpec] = Field(None, description="F(s) for retraction; default 1.")
    qft_artefact: Optional[str] = Field(
        None, description="Take the retraction C(s) and F(s) from this qft.h5, relative to the spec's folder.")

    @model_validator(mode="after")
    def _one_source(self):
        if self.qft_artefact is not None and (self.controller is not None or self.prefilter is not None):
            raise ValueError("closed_loop.retraction: give either qft_artefact or controller/prefilter, not both")
        if self.qft_artefact is None and self.controller is None:
            raise ValueError("closed_loop.retraction: give its controller (and prefilter) or its qft_artefact")
        return self


class ClosedLoopSpec(Section):
    """The controller and prefilter on the nonlinear circuit (sections 6.3, 6.6)."""

    controller: Optional[ProperTransferFunctionSpec] = Field(
        None, description="C(s), V per m/s of error. Without it (and without qft_artefact) the controller comes "
                          "from --qft or, in the pipeline, from the qft-design stage.")
    prefilter: Optional[ProperTransferFunctionSpec] = Field(None, description="F(s) on the reference; default 1.")
    qft_artefact: Optional[str] = Field(
        None, description="Take C(s) and F(s) from this qft.h5 (hydrosize qft-design), relative to the spec's "
                          "folder, instead of controller/prefilter.")
    sample_rate_hz: float = Field(1000.0, gt=0, le=1e5, description="Controller sample rate, Hz.")
    discretisation: Literal["tustin", "zoh"] = Field("tustin", description="How C(s) and F(s) become C(z), F(z).")
    prewarp_rad_s: Optional[float] = Field(None, gt=0, description="Tustin's match frequency, rad/s; default none.")
    saturation_v: float = Field(10.0, gt=0, le=10, description="Pump command limit, +/- V.")
    dead_band_compensation_v: Optional[float] = Field(
        None, ge=0, le=10,
        description="Added as sign(u)*value to the controller output (section 6.4: 1.82 V); default the "
                    "pump's input_dead_band_v.")
    anti_windup: bool = Field(True, description="Hold the controller state while saturated and the error pushes further.")
    retraction: Optional[RetractionPair] = Field(
        None, description="A second controller and prefilter, in force where the reference is negative (the loop "
                          "scheduled by direction, with bumpless transfer); the section's own pair is in force "
                          "where it is positive. Default: one pair for both directions.")
    references_m_s: list[float] = Field([0.03, -0.03, 0.045, -0.045], min_length=1,
                                        description="Reference velocity steps, m/s (negative: retraction).")
    loads_kg: list[Annotated[float, Field(ge=0, le=1e5)]] = Field([0, 41, 122, 245, 368], min_length=1,
                                                                   description="Attached masses, kg.")
    step_time_s: float = Field(0.2, ge=0, le=100, description="Time of the reference step, s.")
    duration_s: float = Field(4.0, gt=0, le=3600, description="Length of each run, s.")
    settling_band: float = Field(0.02, gt=0, lt=1, description="Settling band, fraction of the step.")
    tracking_lower: Optional[ProperTransferFunctionSpec] = Field(
        default_factory=_thesis_tracking_lower, description="T_L(s): the response's lower bound (eq. 6.17).")
    tracking_upper: Optional[ProperTransferFunctionSpec] = Field(
        default_factory=_thesis_tracking_upper, description="T_U(s): the response's upper bound (eq. 6.16).")
    workers: WorkerCount = Field(-1, description="Worker processes; -1: every core.")

    @model_validator(mode="before")
    @classmethod
    def _old_keys(cls, data):
        if isinstance(data, dict) and "dead_zone_compensation_v" in data:
            data = dict(data)
            warnings.warn(SpecDeprecationWarning(
                "closed_loop.dead_zone_compensation_v is deprecated; write closed_loop.dead_band_compensation_v "
                "(one name for the pump's dead band everywhere)"), stacklevel=2)
            if "dead_band_compensation_v" in data:
                raise ValueError("give dead_band_compensation_v only (dead_zone_compensation_v is its old name)")
            data["dead_band_compensation_v"] = data.pop("dead_zone_compensation_v")
        return data

    @model_validator(mode="after")
    def _checks(self):
        if self.qft_artefact is not None and (self.controller is not None or self.prefilter is not None):
            raise ValueError("closed_loop: give either qft_artefact or controller/prefilter, not both")
        for name in ("loads_kg", "references_m_s"):
            values = getattr(self, name)
            if len(set(values)) < len(values):
                # Each (load, reference) is one run and one group of closed_loop.h5.
                raise ValueError(f"closed_loop.{name}: {values} repeats a value; give each once")
        if any(r == 0 for r in self.references_m_s):
            raise ValueError("closed_loop.references_m_s: every reference step must be non-zero")
        nyquist_rad_s = math.pi * self.sample_rate_hz
        if self.prewarp_rad_s is not None and self.prewarp_rad_s >= nyquist_rad_s:
            raise ValueError(f"closed_loop.prewarp_rad_s: {self.prewarp_rad_s:g} rad/s must be below the Nyquist "
                             f"frequency of sample_rate_hz, {nyquist_rad_s:g} rad/s")
        if self.step_time_s >= self.duration_s:
            raise ValueError("closed_loop.step_time_s must come before the end of the run (duration_s)")
        return self


