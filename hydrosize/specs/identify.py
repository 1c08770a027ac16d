"""The ``identify`` section: chirp experiments and the plant family (chapter 6)."""
from __future__ import annotations

from typing import Annotated, Literal, Optional

from pydantic import Field, model_validator

from hydrosize.specs.base import Section, WorkerCount
from hydrosize.specs.signal import ChirpSignal

__all__ = ["AsymmetricChirp", "IdentifyChirp", "IdentifySpec", "MeasuredRecord", "MeasuredSpec"]

class IdentifyChirp(ChirpSignal):
    """The identification chirp (eqs. 6.10-6.11); defaults are the thesis's.

    ``amplitude_v`` and ``negative_amplitude_v`` are set per experiment
    from ``identify.amplitudes_v`` and ``identify.asymmetric``.
    """

    kind: Literal["chirp"] = Field("chirp", description="Always chirp.")


class AsymmetricChirp(Section):
    """The asymmetric chirp of section 6.2.1: different positive and negative half-waves."""

    amplitude_v: float = Field(2.68, gt=0, le=10, description="Positive half-wave amplitude, V (thesis 2.68).")
    negative_amplitude_v: float = Field(2.28, gt=0, le=10, description="Negative half-wave amplitude, V (thesis 2.28).")
    attached_mass_kg: Optional[float] = Field(
        None, ge=0, le=1e5, description="Load of this experiment, kg; default the case's load.attached_mass_kg.")


class MeasuredRecord(Section):
    """One measured experiment: a CSV or HDF5 file."""

    path: str = Field(description="CSV (header row of column names) or HDF5 (.h5/.hdf5) file, relative to the spec's folder.")
    name: Optional[str] = Field(None, description="Case name; default the file stem.")
    attached_mass_kg: Optional[float] = Field(None, ge=0, le=1e5, description="Load during the record, kg (for labels only).")
    amplitude_v: Optional[float] = Field(None, description="Chirp amplitude, V (for labels only).")


class MeasuredSpec(Section):
    """Rig records to identify instead of simulating; one file per case."""

    files: list[MeasuredRecord] = Field(min_length=1, description="The records, one per case.")
    time_column: str = Field("t", description="Column (CSV) or dataset (HDF5) of time, s.")
    input_column: str = Field("u", description="Column or dataset of the pump command, V.")
    output_column: str = Field("v", description="Column or dataset of the piston velocity, m/s.")
    hdf5_group: str = Field("/", description="HDF5 group holding the three datasets.")


class IdentifySpec(Section):
    """Chirp experiments, frequency responses, transfer-function fits and the plant family (chapter 6)."""

    loads_kg: list[Annotated[float, Field(ge=0, le=1e5)]] = Field(
        [0.0, 122.0, 245.0, 368.0], min_length=1,
        description="Attached masses of the grid, kg (thesis); each in [0, 1e5] as load.attached_mass_kg.")
    amplitudes_v: list[float] = Field([1.18, 2.68, 4.18], min_length=1, description="Symmetric chirp amplitudes of the grid, V (thesis).")
    asymmetric: Optional[AsymmetricChirp] = Field(
        default_factory=AsymmetricChirp, description="The extra asymmetric chirp; null to leave it out.")
    chirp: IdentifyChirp = Field(default_factory=IdentifyChirp, description="Chirp settings shared by every experiment.")
    direction: Optional[Literal["extension", "retraction"]] = Field(
        None, description="One-directional experiments (issue 18): each chirp rides on the command that holds "
                          "mean_speed_m_s in this direction, from the far end of the stroke, so the velocity keeps "
                          "its sign and the family is that direction's. Default: chirps about rest (both directions).")
    linearised: bool = Field(
        False, description="Run the chirps on the model linearised about steady motion at mean_speed_m_s through each "
                           "of operating_positions_m (in direction, or in both directions where direction is null), "
                           "not on the nonlinear model: the small-signal plant of a direction, free of the stroke's "
                           "limit. One case per load, direction and position; the first amplitude sets the chirp.")
    operating_positions_m: list[float] = Field(
        [0.0], min_length=1, description="Where a linearised experiment freezes the circuit, m from mid-stroke.")
    mean_speed_m_s: float = Field(0.01, gt=0, le=1, description="Mean speed of a one-directional experiment, m/s.")
    run_up_s: float = Field(1.5, ge=0, le=60, description="A one-directional experiment's record leaves out its first run_up_s, where the actuator accelerates from rest to the mean speed, s.")
    stroke_margin_m: float = Field(0.02, ge=0, le=1, description="A one-directional experiment starts and must end this far from the end stops, m; the chirp is shortened to fit the stroke.")
    measured: Optional[MeasuredSpec] = Field(None, description="Identify these records instead of simulating the grid.")
    window_lengths_s: Optional[list[float]] = Field(
        None, min_length=1,
        description="Window lengths of the composite estimate, s; default five from T/2 down to T/10 (T the record length).")
    overlap: float = Field(0.8, ge=0, lt=1, description="Overlap of successive windows, fraction (CIFER: 0.8).")
    grid_omega_min_rad_s: Optional[float] = Field(None, gt=0, description="Lowest frequency of the log grid, rad/s; default the chirp's omega_min.")
    grid_omega_max_rad_s: Optional[float] = Field(None, gt=0, description="Highest frequency of the log grid, rad/s; default the chirp's omega_max.")
    grid_points: int = Field(100, ge=10, le=5000, description="Points of the log frequency grid.")
    detrend: Literal["linear", "mean"] = Field("linear", description="What is removed from each window before the taper (linear: also a velocity drift).")
    band_rad_s: tuple[float, float] = Field((0.37, 7.5), description="Fit band, rad/s (thesis 0.37-7.5).")
    coherence_min: float = Field(0.6, ge=0, lt=1, description="Points of the band with lower coherence are left out of the fit (thesis 0.6).")
    numerator_order: int = Field(1, ge=0, le=6, description="Numerator order (TF1/TF2: 1).")
    denominator_order: int = Field(2, ge=1, le=8, description="Denominator order (TF1/TF2: 2); its leading coefficient is 1.")
    minimum_phase: bool = Field(
        True, description="Numerator coefficients of one sign: no right-half-plane zero up to second order (the "
                          "actuator's velocity response has none; a pole-zero pair below the band otherwise comes "
                          "back with its zero across the axis).")
    fit_delay: bool = Field(False, description="Also fit a pure delay e^(-s tau).")
    max_delay_s: float = Field(0.5, gt=0, le=10, description="Upper bound of the fitted delay, s.")
    max_cost: float = Field(100.0, gt=0, description="Flag a case whose cost J exceeds this (CIFER: <= 100 acceptable).")
    max_tic: float = Field(0.3, gt=0, le=1, description="Flag a case whose time-domain TIC exceeds this.")
    min_band_points: int = Field(10, ge=1, description="Flag a case with fewer coherent points than this in the band.")
    max_interval_percent: float = Field(40.0, gt=0, description="Flag a coefficient as not determined when the half-width of its 95 % interval (from the record's own noise) exceeds this % of its value (40: a standard error of about 20 %, CIFER's Cramer-Rao guideline).")
    exclude_flagged: bool = Field(False, description="Leave flagged cases out of family/num and family/den (they stay under cases/).")
    workers: WorkerCount = Field(-1, description="Worker processes for the experiments; -1: every core.")

    @model_validator(mode="after")
    def _consistent(self):
        low, high = self.band_rad_s
        if not 0 < low < high:
            raise ValueError("identify.band_rad_s: need 0 < lower < upper")
        grid_low = self.grid_omega_min_rad_s or self.chirp.omega_min_rad_s
        grid_high = self.grid_omega_max_rad_s or self.chirp.omega_max_rad_s
        if not grid_low < grid_high:
            raise ValueError("identify: grid_omega_min_rad_s must be below grid_omega_max_rad_s")
        if self.numerator_order > self.denominator_order:
            raise ValueError("identify.numerator_order must not exceed denominator_order (a proper transfer function)")
        if self.window_lengths_s is not None and any(w <= 0 for w in self.window_lengths_s):
            raise ValueError("identify.window_lengths_s: every window length must be positive")
        if self.measured is None and self.window_lengths_s is not None and max(self.window_lengths_s) > self.chirp.duration_s:
            raise ValueError("identify.window_lengths_s: a window cannot be longer than the chirp's duration_s")
        if any(a <= 0 or a > 10 for a in self.amplitudes_v):
            raise ValueError("identify.amplitudes_v: each amplitude must lie in (0, 10] V")
        if self.direction is not None and self.asymmetric is not None:
            raise ValueError("identify.asymmetric: a one-directional experiment has no asymmetric chirp; "
                             "give asymmetric: null with identify.direction")
        if self.linearised and self.asymmetric is not None:
            raise ValueError("identify.asymmetric: a linearised experiment has no asymmetric chirp; "
                             "give asymmetric: null with identify.linearised")
        if self.linearised and self.measured is not None:
            raise ValueError("identify.linearised linearises the model; measured records are identified as they are")
        if self.direction is not None and self.measured is not None:
            raise ValueError("identify.direction sets up simulated experiments; measured records say their own")
        return self

    def grid_rad_s(self):
        """The log frequency grid's (lowest, highest, points)."""
        return (self.grid_omega_min_rad_s or self.chirp.omega_min_rad_s,
                self.grid_omega_max_rad_s or self.chirp.omega_max_rad_s, self.grid_points)


