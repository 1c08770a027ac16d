"""The ``signal`` section: the pump command of a run."""
from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

from pydantic import Field, field_validator, model_validator

from hydrosize.specs.base import Section

__all__ = ["CHIRP_NOISE_RATE_HZ", "check_rates", "ChirpSignal", "CsvSignal", "MultistepSignal",
           "SquareSignal", "StepSignal"]

# The rate the chirp's noise is drawn at (hydrosize.sim.signals draws it there, independent of the
# solver step); its low-pass at omega_max must lie below this rate's Nyquist frequency.
CHIRP_NOISE_RATE_HZ = 200.0


class _SignalCommon(Section):
    amplitude_v: float = Field(2.0, ge=-10, le=10, description="Amplitude, V.")
    offset_v: float = Field(0.0, ge=-10, le=10, description="Constant added to the signal, V.")
    dead_band_compensation_v: float = Field(
        0.0, ge=0, le=10,
        description="Added as sign(u)*value to every non-zero command, V (1.82 V on the rig).")


class StepSignal(_SignalCommon):
    """u = amplitude for t >= start_s."""

    kind: Literal["step"]
    start_s: float = Field(0.5, ge=0, description="Step time, s.")
    duration_s: float = Field(5.0, gt=0, le=3600, description="Record length, s.")


class SquareSignal(_SignalCommon):
    """Alternating step: +amplitude, -amplitude, ... each for half a period."""

    kind: Literal["square"]
    period_s: float = Field(4.0, gt=0, description="Period, s.")
    start_s: float = Field(0.5, ge=0, description="Time of the first step, s.")
    duration_s: float = Field(12.5, gt=0, le=3600, description="Record length, s.")


class MultistepSignal(_SignalCommon):
    """Multistep polynomial: holds between levels joined by quintic ramps.

    ``u = offset + amplitude * l(t)``: level ``l_k`` is held for ``hold_s``,
    then ``l(t) = l_k + (l_{k+1} - l_k) S(tau)`` over ``ramp_s`` with
    ``S(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero slope and curvature at
    both ends). The default levels extend, retract through the centre and
    extend back, visiting quadrants 1, 4, 3, 2 under the arm load.
    """

    kind: Literal["multistep"]
    amplitude_v: float = Field(1.5, ge=-10, le=10, description="Scale of the levels, V.")
    levels: list[float] = Field(
        [0, 0.5, 1, 0.5, 0, -0.5, -1, -0.5, 0, 0.5, 1, 0.5, 0], min_length=2,
        description="Normalised levels (-1..1), visited in order.")
    hold_s: float = Field(1.0, gt=0, le=600, description="Hold time at each level, s.")
    ramp_s: float = Field(0.5, gt=0, le=600, description="Ramp time between levels, s.")

    @field_validator("levels")
    @classmethod
    def _normalised(cls, levels):
        if any(abs(level) > 1 for level in levels):
            raise ValueError("levels are normalised: each must lie in [-1, 1]")
        return levels

    @property
    def duration_s(self) -> float:
        return len(self.levels) * self.hold_s + (len(self.levels) - 1) * self.ramp_s


class ChirpSignal(_SignalCommon):
    """The thesis's exponential chirp (eqs. 6.10-6.11) with fades and noise."""

    kind: Literal["chirp"]
    amplitude_v: float = Field(2.68, ge=-10, le=10, description="Amplitude, V (thesis 1.18, 2.68, 4.18).")
    negative_amplitude_v: Optional[float] = Field(
        None, ge=0, le=10,
        description="Amplitude of the negative half-waves, V, for the asymmetric chirp (thesis 2.28); "
                    "default: amplitude_v.")
    omega_min_rad_s: float = Field(0.376, gt=0, description="omega_min, rad/s.")
    omega_max_rad_s: float = Field(18.85, gt=0, description="omega_max, rad/s.")
    duration_s: float = Field(70.0, gt=0, le=3600, description="Record length T, s.")
    h1: float = Field(4.0, gt=0, le=20, description="H_1 of eq. 6.11, -.")
    fade_in_fraction: float = Field(0.25, ge=0, le=1, description="Raised-cosine fade-in, fraction of T.")
    fade_out_fraction: float = Field(0.33, ge=0, le=1, description="Raised-cosine fade-out, fraction of T.")
    noise_fraction: float = Field(0.10, ge=0, le=1, description="White noise RMS over amplitude, -.")
    noise_seed: int = Field(0, ge=0, description="Seed of the noise generator.")

    @model_validator(mode="after")
    def _consistent(self):
        if self.omega_max_rad_s <= self.omega_min_rad_s:
            raise ValueError("omega_max_rad_s must exceed omega_min_rad_s")
        if self.fade_in_fraction + self.fade_out_fraction > 1:
            raise ValueError("fade_in_fraction + fade_out_fraction must not exceed 1")
        return self


class CsvSignal(_SignalCommon):
    """A user record: CSV with columns ``t,u`` (s, V), linearly interpolated."""

    kind: Literal["csv"]
    amplitude_v: float = Field(1.0, ge=-10, le=10, description="Scale applied to the file's u column, -.")
    path: str = Field(description="CSV file, relative to the spec's folder; header t,u.")


SignalSpec = Annotated[Union[StepSignal, SquareSignal, MultistepSignal, ChirpSignal, CsvSignal],
                       Field(discriminator="kind")]


def check_rates(signal, where: str, output_rate_hz: float):
    """Refuse a command the saved series cannot show: a chirp above the Nyquist
    frequency of ``output_rate_hz`` (or, with noise, of the noise's own rate), a
    square wave shorter than two output samples.

    Parameters
    ----------
    signal : signal spec
        ``signal`` or ``identify.chirp``.
    where : str
        Its place in the spec (``signal``), for the message.
    output_rate_hz : float
        ``solver.output_rate_hz``; the integration step is never longer than its period.

    Raises
    ------
    ValueError
        Naming the field and the range allowed.
    """
    if isinstance(signal, ChirpSignal):
        limit_rad_s = math.pi * output_rate_hz
        reason = "pi x solver.output_rate_hz, the Nyquist frequency of the saved series"
        if signal.noise_fraction > 0 and math.pi * CHIRP_NOISE_RATE_HZ < limit_rad_s:
            limit_rad_s = math.pi * CHIRP_NOISE_RATE_HZ
            reason = (f"pi x the {CHIRP_NOISE_RATE_HZ:g} Hz its noise is drawn at; with noise_fraction: 0, "
                      f"up to {math.pi * output_rate_hz:.4g} rad/s")
        if signal.omega_max_rad_s >= limit_rad_s:
            raise ValueError(f"{where}.omega_max_rad_s: {signal.omega_max_rad_s:g} rad/s must be below "
                             f"{limit_rad_s:.4g} rad/s ({reason})")
    if isinstance(signal, SquareSignal) and signal.period_s < 2.0 / output_rate_hz:
        raise ValueError(f"{where}.period_s: {signal.period_s:g} s must be at least two samples of "
                         f"solver.output_rate_hz, {2.0 / output_rate_hz:g} s")
