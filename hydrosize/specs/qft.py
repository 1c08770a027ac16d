"""The ``qft`` section of a case spec (pydantic v2).

A QFT case is a full case spec (``circuit: {configuration: 1}`` and defaults
elsewhere) with a ``qft`` section: the plant family (inline or
``family_from`` an identification artefact), the closed-loop specs, the
controller (given or searched), the prefilter (given or designed), the
analysis grid and an optional discretisation.
"""
from __future__ import annotations

from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import Field, field_validator, model_validator

from hydrosize.lti.uncertain import ExpressionError, UncertainPlant
from hydrosize.specs.base import Section
from hydrosize.specs.transfer_function import (ProperTransferFunctionSpec, TransferFunctionSpec,
                                                  _check_proper)

__all__ = ["MAX_NONAFFINE_PARAMETERS", "MIN_TRACKING_SPREAD_DB", "AutoControllerSpec", "AutoPrefilterSpec",
           "DiscretiseSpec", "FrdFamilySpec", "FrdPlantSpec", "GivenControllerSpec", "IntervalFamilySpec",
           "ListFamilySpec", "MagnitudeSpec", "ParametricFamilySpec", "PlantTfSpec", "QftAnalysisSpec",
           "QftSpec", "QftSpecsSpec", "TrackingSpec"]


Coefficient = Union[float, tuple[float, float]]


class IntervalFamilySpec(Section):
    """Coefficient intervals of (num)/(den), as Tables 6.1/6.2."""

    kind: Literal["intervals"]
    numerator: list[Coefficient] = Field(min_length=1, description="Numerator coefficients, highest power first: a number or [low, high].")
    denominator: list[Coefficient] = Field(min_length=1, description="Denominator coefficients, highest power first: a number or [low, high].")
    nominal: Optional[list[float]] = Field(None, description="Every coefficient of the nominal plant (numerator then denominator); default each interval's low end.")
    edge_points: int = Field(1, ge=0, le=20, description="Design template: points inside each edge of the parameter box (besides the vertices).")
    grid_points: int = Field(2, ge=0, le=10, description="Design template: interior grid points per uncertain coefficient.")
    analysis_edge_points: int = Field(3, ge=0, le=40, description="Analysis plant set: points inside each edge.")
    analysis_grid_points: int = Field(4, ge=0, le=12, description="Analysis plant set: interior grid points per uncertain coefficient.")

    @field_validator("numerator", "denominator")
    @classmethod
    def _ordered(cls, coefficients):
        for c in coefficients:
            if isinstance(c, tuple) and c[1] < c[0]:
                raise ValueError(f"interval [{c[0]:g}, {c[1]:g}] has low > high")
        return coefficients

    @model_validator(mode="after")
    def _nominal_inside(self):
        lows = [c[0] if isinstance(c, tuple) else c for c in self.numerator + self.denominator]
        highs = [c[1] if isinstance(c, tuple) else c for c in self.numerator + self.denominator]
        if abs(highs[len(self.numerator)]) == 0:
            raise ValueError("the leading denominator coefficient must not be zero")
        if self.nominal is not None:
            if len(self.nominal) != len(lows):
                raise ValueError(f"nominal needs {len(lows)} coefficients (numerator then denominator)")
            for v, lo, hi in zip(self.nominal, lows, highs):
                if not lo <= v <= hi:
                    raise ValueError(f"nominal coefficient {v:g} outside its interval [{lo:g}, {hi:g}]")
        self.uncertain_plant().check()
        return self

    def uncertain_plant(self) -> UncertainPlant:
        """The box: each free coefficient a parameter (``b1, b0, a1, a0`` for 1/2)."""
        return UncertainPlant.from_intervals(self.numerator, self.denominator, self.nominal)


# A family whose coefficients are not affine in its parameters is searched on a dense
# sample of its box (its size grows as 6^p): at most this many parameters.
MAX_NONAFFINE_PARAMETERS = 6


class ParametricFamilySpec(Section):
    """Named parameters with intervals, and each coefficient an expression of them
    (``k*a``): the family P(s) = k a/(s(s + a)) that coefficient intervals cannot write."""

    kind: Literal["parametric"]
    parameters: dict[str, tuple[float, float]] = Field(min_length=1, max_length=12, description="Each parameter's [low, high].")
    numerator: list[Union[float, str]] = Field(min_length=1, max_length=12, description="Numerator coefficients, highest power first: numbers or expressions of the parameters (+ - * / **, parentheses).")
    denominator: list[Union[float, str]] = Field(min_length=1, max_length=12, description="Denominator coefficients, highest power first: numbers or expressions.")
    nominal: Optional[dict[str, float]] = Field(None, description="The nominal plant's parameters; default each one's low end.")
    edge_points: int = Field(1, ge=0, le=20, description="Design template: points inside each edge of the parameter box.")
    grid_points: int = Field(2, ge=0, le=10, description="Design template: interior grid points per parameter.")
    analysis_edge_points: int = Field(3, ge=0, le=40, description="Analysis plant set (the step responses, the sampled analysis): points inside each edge.")
    analysis_grid_points: int = Field(4, ge=0, le=12, description="Analysis plant set: interior grid points per parameter.")

    @model_validator(mode="after")
    def _plant(self):
        for name, (lo, hi) in self.parameters.items():
            if not name.isidentifier():
                raise ValueError(f"parameters: {name!r} is not a name (letters, digits, _)")
            if hi < lo:
                raise ValueError(f"parameters.{name}: [{lo:g}, {hi:g}] has low > high")
        if self.nominal is not None:
            unknown = sorted(set(self.nominal) - set(self.parameters))
            missing = sorted(set(self.parameters) - set(self.nominal))
            if unknown or missing:
                raise ValueError(f"nominal: needs exactly the parameters {', '.join(self.parameters)}"
                                 + (f" (unknown: {', '.join(unknown)})" if unknown else "")
                                 + (f" (missing: {', '.join(missing)})" if missing else ""))
            for name, v in self.nominal.items():
                lo, hi = self.parameters[name]
                if not lo <= v <= hi:
                    raise ValueError(f"nominal.{name}: {v:g} outside [{lo:g}, {hi:g}]")
        try:
            plant = self.uncertain_plant()
        except ExpressionError as exc:
            raise ValueError(f"expression {exc}") from None
        if not plant.affine and plant.size > MAX_NONAFFINE_PARAMETERS:
            raise ValueError(f"parameters: {plant.size} parameters with coefficients that are not affine in them; "
                             f"at most {MAX_NONAFFINE_PARAMETERS} (the worst-case search samples the box densely)")
        plant.check()
        return self

    def uncertain_plant(self) -> UncertainPlant:
        """The box and the coefficient expressions."""
        return UncertainPlant.from_expressions(self.parameters, self.numerator, self.denominator, self.nominal)


class PlantTfSpec(Section):
    """One plant of a listed family."""

    num: list[float] = Field(min_length=1, description="Numerator coefficients, highest power first.")
    den: list[float] = Field(min_length=1, description="Denominator coefficients, highest power first.")

    @model_validator(mode="after")
    def _a_plant(self):
        if self.den[0] == 0:
            raise ValueError("den: the leading coefficient must not be zero (drop leading zeros; "
                             "an all-zero denominator is no plant)")
        if not any(self.num):
            raise ValueError("num: every coefficient is zero (a plant that passes nothing)")
        num = np.trim_zeros(np.asarray(self.num, dtype=float), "f")
        if num.size > len(self.den):
            raise ValueError(f"improper: numerator degree {num.size - 1} above the denominator's "
                             f"{len(self.den) - 1}; a physical plant has no more zeros than poles")
        return self


class ListFamilySpec(Section):
    """A family given as a list of transfer functions."""

    kind: Literal["list"]
    plants: list[PlantTfSpec] = Field(min_length=1, description="The plants.")
    nominal_index: int = Field(0, ge=0, description="Which plant is the nominal.")

    @model_validator(mode="after")
    def _nominal_exists(self):
        if self.nominal_index >= len(self.plants):
            raise ValueError(f"nominal_index {self.nominal_index} but only {len(self.plants)} plants")
        return self


class FrdPlantSpec(Section):
    """Frequency-response data of one plant."""

    magnitude_db: list[float] = Field(description="|P(jw)|, dB, one per frequency.")
    phase_deg: list[float] = Field(description="Phase of P(jw), degrees, one per frequency.")


class FrdFamilySpec(Section):
    """A family given as frequency-response data (no poles: stability is not checked)."""

    kind: Literal["frd"]
    frequency_rad_s: list[float] = Field(min_length=2, description="Increasing frequencies, rad/s.")
    plants: list[FrdPlantSpec] = Field(min_length=1, description="The plants' responses.")
    nominal_index: int = Field(0, ge=0, description="Which plant is the nominal.")

    @model_validator(mode="after")
    def _shapes(self):
        w = self.frequency_rad_s
        if any(b <= a for a, b in zip(w, w[1:])) or w[0] <= 0:
            raise ValueError("frequency_rad_s must be positive and increasing")
        for i, p in enumerate(self.plants):
            if len(p.magnitude_db) != len(w) or len(p.phase_deg) != len(w):
                raise ValueError(f"plants[{i}]: magnitude_db and phase_deg need {len(w)} values")
        if self.nominal_index >= len(self.plants):
            raise ValueError(f"nominal_index {self.nominal_index} but only {len(self.plants)} plants")
        return self


FamilySpec = Annotated[Union[IntervalFamilySpec, ParametricFamilySpec, ListFamilySpec, FrdFamilySpec],
                       Field(discriminator="kind")]


class MagnitudeSpec(Section):
    """A closed-loop magnitude bound: a constant ``max`` (linear) or a weight TF, over a frequency range."""

    max: Optional[float] = Field(None, gt=0, le=1e6, description="Constant bound, linear magnitude (e.g. 1.6).")
    weight: Optional[TransferFunctionSpec] = Field(None, description="Frequency-dependent bound |W(jw)|.")
    frequency_min_rad_s: float = Field(0.0, ge=0, description="Lowest frequency where it applies, rad/s.")
    frequency_max_rad_s: float = Field(1e12, gt=0, description="Highest frequency where it applies, rad/s.")

    @model_validator(mode="after")
    def _one(self):
        if (self.max is None) == (self.weight is None):
            raise ValueError("give exactly one of max or weight")
        if self.frequency_max_rad_s <= self.frequency_min_rad_s:
            raise ValueError("frequency_max_rad_s must exceed frequency_min_rad_s")
        return self


# T_U and T_L closer than this anywhere in the band leave no room for the family's spread:
# the bounds degenerate (T_U = T_L once wrote a design of nothing, exit 0).
MIN_TRACKING_SPREAD_DB = 0.01


class TrackingSpec(Section):
    """Tracking: |T_L(jw)| <= |F T(jw)| <= |T_U(jw)| over the band."""

    lower: ProperTransferFunctionSpec = Field(description="T_L(s), the slow bound.")
    upper: ProperTransferFunctionSpec = Field(description="T_U(s), the fast bound.")
    band_rad_s: tuple[float, float] = Field((0.37, 7.5), description="Tracking band [low, high], rad/s (the fit band).")

    @model_validator(mode="after")
    def _feasible(self):
        low, high = self.band_rad_s
        if not 0 < low < high:
            raise ValueError("band_rad_s must be [low, high] with 0 < low < high")
        w = np.geomspace(low, high, 400)
        lower_db, upper_db = 20 * np.log10(self.lower.magnitude(w)), 20 * np.log10(self.upper.magnitude(w))
        bad = np.flatnonzero(upper_db < lower_db + 20 * np.log10(1 - 1e-9))
        if bad.size:
            k = bad[0]
            raise ValueError(
                f"infeasible: |T_U| = {upper_db[k]:.3g} dB is below |T_L| = {lower_db[k]:.3g} dB "
                f"at {w[k]:.4g} rad/s (are lower and upper swapped? see docs/qft.md)")
        spread = upper_db - lower_db
        k = int(np.argmin(spread))
        if spread[k] < MIN_TRACKING_SPREAD_DB:
            raise ValueError(
                f"T_U and T_L are {spread[k]:.3g} dB apart at {w[k]:.4g} rad/s: the family's spread in "
                f"|T| must fit between them, so they must differ by at least {MIN_TRACKING_SPREAD_DB:g} dB "
                f"across the band (Tables 6.1/6.2's bounds: 0.09 dB at 0.37 rad/s)")
        return self



class QftSpecsSpec(Section):
    """The closed-loop specs (eqs. 6.13-6.17 by default: robust stability 1.6)."""

    robust_stability: MagnitudeSpec = Field(default_factory=lambda: MagnitudeSpec(max=1.6),
                                            description="|L/(1+L)| <= W_s (default 1.6 at every frequency).")
    tracking: Optional[TrackingSpec] = Field(None, description="Tracking bounds T_L, T_U over the band.")
    sensitivity: Optional[MagnitudeSpec] = Field(None, description="|1/(1+L)| <= W.")
    output_disturbance: Optional[MagnitudeSpec] = Field(None, description="|1/(1+L)| <= W (output disturbance to output).")
    input_disturbance: Optional[MagnitudeSpec] = Field(None, description="|P/(1+L)| <= W.")
    effort: Optional[MagnitudeSpec] = Field(None, description="|G/(1+L)| <= W (control effort).")


class GivenControllerSpec(TransferFunctionSpec):
    """A controller (or prefilter) given in the spec, in the one transfer-function syntax."""

    mode: Literal["given"]

    @model_validator(mode="after")
    def _proper(self):
        _check_proper(self)
        return self


class AutoControllerSpec(Section):
    """Automatic loop shaping: the structure searched and the search settings."""

    mode: Literal["auto"]
    integrators: Optional[int] = Field(None, ge=0, le=2, description="Poles at the origin; default from the plant and the tracking spec: enough for a type-1 loop where T_L(0) = T_U(0) (zero steady-state error), none otherwise, less the plant's own poles at the origin.")
    real_zeros: int = Field(2, ge=0, le=4, description="Real zeros searched.")
    real_poles: int = Field(2, ge=0, le=4, description="Real poles searched.")
    complex_zero_pairs: int = Field(0, ge=0, le=2, description="Complex zero pairs searched.")
    complex_pole_pairs: int = Field(0, ge=0, le=2, description="Complex pole pairs searched.")
    corner_range_rad_s: tuple[float, float] = Field((1e-3, 1e5), description="Range of every corner frequency searched, rad/s; a sampled design's corners stay at or below the Nyquist frequency pi/T.")
    cost: Literal["noise_band", "high_frequency_gain"] = Field("noise_band", description="What the search minimises: noise_band, the controller's peak gain over the band where sensor noise reaches the command (qft.noise_band_rad_s), or high_frequency_gain, the classic |lim s^r C| of the QFT literature (a corner pushed past the band lowers it while the gain in the band stays).")
    margin_db: float = Field(0.2, ge=0, le=20, description="Clearance demanded from every bound, dB.")
    tracking_slack_fraction: float = Field(0.15, ge=0, lt=1, description="Fraction of the tracking spread (dB) left to the prefilter.")
    max_rounds: int = Field(8, ge=1, le=30, description="Cutting-plane rounds (search, dense check, add the worst frequency and plant).")
    generations: int = Field(60, ge=10, le=5000, description="Generations of each start's global search (differential evolution, then Nelder-Mead); the cutting-plane rounds after it polish locally.")
    restarts: int = Field(4, ge=1, le=64, description="Independent starts of the global search (run in parallel on the cores), cycling through the structure's limiting cases; the best goes on to the cutting planes, with the best of another basin.")
    seed: int = Field(0, ge=0, description="Seed of the global search.")

    @model_validator(mode="after")
    def _proper(self):
        poles = (self.integrators or 0) + self.real_poles + 2 * self.complex_pole_pairs
        zeros = self.real_zeros + 2 * self.complex_zero_pairs
        if zeros > poles and self.integrators is not None:
            raise ValueError(f"improper controller: {zeros} zeros but {poles} poles")
        if not 0 < self.corner_range_rad_s[0] < self.corner_range_rad_s[1]:
            raise ValueError("corner_range_rad_s must be [low, high] with 0 < low < high")
        return self


ControllerSpec = Annotated[Union[GivenControllerSpec, AutoControllerSpec], Field(discriminator="mode")]


class AutoPrefilterSpec(Section):
    """Automatic prefilter: F = gain*prod(s/z+1)/prod(s/p+1) placed inside the tracking window."""

    mode: Literal["auto"]
    real_zeros: int = Field(1, ge=0, le=4, description="Real zeros.")
    real_poles: int = Field(2, ge=0, le=4, description="Real poles.")
    corner_range_rad_s: tuple[float, float] = Field((1e-2, 1e4), description="Range of the corners, rad/s.")
    match_dc_gain: bool = Field(
        True, description="With an integrating controller, hold F(0) at the tracking bounds' common DC gain "
                          "|T_L(0)| = |T_U(0)| (1 for the thesis's): every plant's T(0) is then 1, so any other "
                          "F(0) is a steady-state error the band cannot see. Without integral action, where the "
                          "bounds' DC gains differ, or false, the gain is searched with the corners.")

    @model_validator(mode="after")
    def _proper(self):
        if self.real_zeros > self.real_poles:
            raise ValueError("improper prefilter: more zeros than poles")
        return self


PrefilterSpec = Annotated[Union[GivenControllerSpec, AutoPrefilterSpec], Field(discriminator="mode")]


class QftAnalysisSpec(Section):
    """The independent analysis grid."""

    frequency_min_rad_s: Optional[float] = Field(None, gt=0, description="Lowest frequency; default band low / 100, rad/s.")
    frequency_max_rad_s: Optional[float] = Field(None, gt=0, description="Highest frequency; default 1e6 rad/s.")
    points: int = Field(800, ge=50, le=20000, description="Log-spaced frequencies.")
    step_duration_s: float = Field(4.0, gt=0, le=1000, description="Length of the step responses, s.")
    step_points: int = Field(801, ge=50, le=100000, description="Samples of the step responses.")


class DiscretiseSpec(Section):
    """A sampled implementation of C and F."""

    sample_time_s: float = Field(gt=0, le=10, description="Sample time T_s, s.")
    method: Literal["tustin", "zoh"] = Field("tustin", description="tustin (bilinear, prewarped) or zoh.")
    prewarp_frequency_rad_s: Optional[float] = Field(
        None, gt=0, description="Tustin prewarp frequency, rad/s; default the nominal crossover (capped below Nyquist).")


class QftSpec(Section):
    """``hydrosize qft-design``: family, specs, controller, prefilter, analysis, discretisation."""

    family: Optional[FamilySpec] = Field(None, description="The plant family inline (intervals, list or frd).")
    family_from: Optional[str] = Field(
        None, description="identify.h5 whose family/ group holds the plants (num, den per case); relative to the spec's folder.")
    specs: QftSpecsSpec = Field(default_factory=QftSpecsSpec, description="Closed-loop specs.")
    design_frequencies_rad_s: Optional[list[float]] = Field(
        None, description="Design frequencies inside the band; default 8 log-spaced across the tracking band, rad/s.")
    stability_frequencies_rad_s: Optional[list[float]] = Field(
        None, description="Extra design frequencies for the stability-type specs; default 24 log-spaced from 2x band high to 1e5 rad/s.")
    noise_band_rad_s: Optional[tuple[float, float]] = Field(None, description="Band where sensor noise reaches the pump command, [low, high] rad/s: the controller's peak gain over it is reported and is the automatic search's cost. Default: from the nominal loop's crossover to the Nyquist frequency (sampled) or to two decades above crossover (continuous).")
    phase_step_deg: float = Field(1.0, gt=0, le=30, description="Phase grid of the stored and plotted bounds, degrees.")
    controller: ControllerSpec = Field(default_factory=lambda: AutoControllerSpec(mode="auto"),
                                       description="given (gain, zeros, poles) or auto (structure searched).")
    prefilter: PrefilterSpec = Field(default_factory=lambda: AutoPrefilterSpec(mode="auto"),
                                     description="given, or auto (designed after the controller).")
    analysis: QftAnalysisSpec = Field(default_factory=QftAnalysisSpec, description="Dense analysis grid.")
    discretise: Optional[DiscretiseSpec] = Field(None, description="Sampled C(z), F(z) and the analysis repeated on them.")

    @model_validator(mode="after")
    def _one_family(self):
        if (self.family is None) == (self.family_from is None):
            raise ValueError("give exactly one of family (inline) or family_from (an identify.h5)")
        for name in ("design_frequencies_rad_s", "stability_frequencies_rad_s"):
            values = getattr(self, name)
            if values is not None and (not values or min(values) <= 0):
                raise ValueError(f"{name} must be positive frequencies")
        if isinstance(self.family, FrdFamilySpec) and self.discretise is not None:
            raise ValueError("discretise needs a rational family (transfer functions), not frd")
        band = self.noise_band_rad_s
        if band is not None:
            if not 0 < band[0] < band[1] < float("inf"):
                raise ValueError("noise_band_rad_s must be [low, high] with 0 < low < high rad/s")
            if self.discretise is not None and band[1] > np.pi / self.discretise.sample_time_s:
                raise ValueError(f"noise_band_rad_s: its top {band[1]:g} rad/s is above the Nyquist frequency "
                                 f"{np.pi / self.discretise.sample_time_s:.6g} rad/s of the sampled controller")
        return self
