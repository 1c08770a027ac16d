"""The ``calibrate`` section: the circuit's unknown physical parameters fitted
to rig records by weighted nonlinear least squares (docs/calibrate.md)."""
from __future__ import annotations

from typing import Literal, Optional, Union

from pydantic import Field, model_validator

from hydrosize.specs.base import Section, WorkerCount
from hydrosize.specs.optimize import _distinct_paths
from hydrosize.specs.params import parameter

__all__ = ["CHANNELS", "COMMAND_LIMIT_V", "DEMO_FOLDER", "TIE_PREFIX", "CalibrateBounds", "CalibrateRecord",
           "CalibrateSpec", "ChannelSpec"]

# The channels a record may carry: the simulated series they are compared with.
CHANNELS = ("x", "v", "p_A", "p_B")
# A tie is written ``same_as <other path>``.
TIE_PREFIX = "same_as "
# The folder of the shipped examples' records (hydrosize.calibrate.demo writes them into runs/<it>).
DEMO_FOLDER = "calibrate_demo"
# The command a pump takes, V (the signals' range).
COMMAND_LIMIT_V = 10.0


class CalibrateBounds(Section):
    """A fitted parameter with its scale: ``{bounds: [lower, upper], scale: log|linear}``."""

    bounds: tuple[float, float] = Field(description="Lower and upper bound, in the parameter's unit.")
    scale: Optional[Literal["log", "linear"]] = Field(
        None, description="Fit space: log (default for strictly positive bounds) or linear.")


class ChannelSpec(Section):
    """How a measured channel weighs in the fit: its noise level or a weight (one of the two)."""

    noise: Optional[float] = Field(None, gt=0, description="Sensor noise, standard deviation in the channel's unit (m, m/s, Pa); the residual is divided by it.")
    weight: Optional[float] = Field(None, gt=0, description="Weight per channel unit (the residual is multiplied by it), when the noise is not known.")
    column: Optional[str] = Field(None, description="Column (CSV) or dataset (HDF5) holding the channel; default the channel's name.")

    @model_validator(mode="after")
    def _one_of(self):
        if (self.noise is None) == (self.weight is None):
            raise ValueError("give the channel either noise or weight (one of the two)")
        return self

    @property
    def scale(self) -> float:
        """Factor of the channel's residual: 1/noise or the weight, per channel unit."""
        return 1.0 / self.noise if self.noise is not None else float(self.weight)


class CalibrateRecord(Section):
    """One rig record: a CSV or HDF5 file with time, the command and measured channels."""

    path: str = Field(description="CSV (header row of column names) or HDF5 (.h5/.hdf5) file, relative to the spec's folder.")
    name: Optional[str] = Field(None, description="Record name; default the file stem.")
    load_kg: float = Field(ge=0, le=1e5, description="Attached mass during the record, kg.")
    initial_position_m: Optional[float] = Field(
        None, description="Piston position at the record's start, m from mid-stroke; default, if the record measures x, "
                          "the mean of x while the command keeps its first value (at most 1 s; else the first "
                          "sample), with x compared up to a constant; else the case's initial.position_m.")
    channels: dict[Literal["x", "v", "p_A", "p_B"], ChannelSpec] = Field(
        min_length=1, description="Measured channels fitted (x m, v m/s, p_A/p_B Pa), each with noise or weight.")
    exclude_s: list[tuple[float, float]] = Field(
        default_factory=list,
        description="Time windows [start, end] (s from the record's first sample) left out of the fit, e.g. where "
                    "a valve limit-cycles (see docs/calibrate.md); with a band limit each is widened by the "
                    "filter's response time, 2/bandwidth_hz, on either side.")
    time_column: str = Field("t", description="Column or dataset of time, s.")
    input_column: str = Field("u", description="Column or dataset of the pump command, V; it drives the simulation.")
    hdf5_group: str = Field("/", description="HDF5 group holding the datasets.")


    @property
    def missing_hint(self) -> str:
        """How to make the record when it is missing: the shipped examples' records are written by
        ``make calibrate-demo`` (``python -m hydrosize.calibrate.demo``); "" for any other record."""
        from pathlib import PurePath

        if DEMO_FOLDER in PurePath(self.path).parts:
            return (f"the shipped examples' records are written by `make calibrate-demo` (or python -m "
                    f"hydrosize.calibrate.demo runs/{DEMO_FOLDER}) from the repository's root")
        return ""

    @model_validator(mode="after")
    def _windows(self):
        for start, end in self.exclude_s:
            if not 0 <= start < end:
                raise ValueError(f"exclude_s: window [{start:g}, {end:g}] must have 0 <= start < end (s from the "
                                 f"record's first sample)")
        return self


class CalibrateSpec(Section):
    """Circuit parameters estimated from rig records, with intervals, correlations and flags."""

    parameters: dict[str, Union[tuple[float, float], CalibrateBounds, str]] = Field(
        min_length=1,
        description="Dotted paths to fit, a circuit field from the circuit (pump.time_constant_s) or from the root, "
                    "a load field from the root (load.arm_mass_kg): [lower, upper] (log scale for positive bounds), "
                    "{bounds: [lower, upper], scale: log|linear}, or 'same_as <other path>' (a tie).")
    records: list[CalibrateRecord] = Field(min_length=1, description="The rig records fitted together.")
    bandwidth_hz: Optional[float] = Field(
        5.0, gt=0, description="Compare the channels below this frequency, Hz (zero-phase low-pass of measured and "
                               "simulated alike, then one sample per noise correlation time): a valve's limit cycle "
                               "above it is compared by its mean, not its phase. null: every sample as it is.")
    max_nfev: int = Field(100, ge=1, le=100_000, description="Residual evaluations per start at most (the Jacobian's not counted).")
    starts: int = Field(3, ge=1, le=1000, description="Local fits: from the case's circuit values, then from the best starts - 1 points of the global pass.")
    global_points: Optional[int] = Field(None, ge=0, le=65536, description="Points of the global first pass: a scrambled Sobol sample of the fit space (rounded up to a power of two), each scored by its cost, the best ones at least 0.1 apart (in the unit box) starting the local fits; default 8 per fitted parameter; 0: none, the local fits start from Sobol points unscored.")
    seed: int = Field(0, ge=0, description="Seed of the Sobol sample's scrambling.")
    detect_cycles: bool = Field(True, description="Find the stretches where a record or the simulation limit-cycles (energy above 4 times bandwidth_hz) and leave them out, as exclude_s does (docs/calibrate.md).")
    max_relative_interval: float = Field(1.0, gt=0, description="Flag a parameter whose 95 % interval is wider than this times its estimate.")
    max_correlation: float = Field(0.95, gt=0, lt=1, description="Flag two parameters whose estimates correlate above this in magnitude.")
    workers: WorkerCount = Field(-1, description="Worker processes for the records' simulations; -1: every core. The result does not depend on it.")

    @model_validator(mode="after")
    def _distinct_names(self):
        names = [record.name for record in self.records if record.name is not None]
        duplicated = sorted({n for n in names if names.count(n) > 1})
        if duplicated:
            raise ValueError(f"calibrate.records: two records named {duplicated[0]!r}; give them distinct names")
        return self

    def free_parameters(self, spec) -> tuple:
        """The fitted parameters of the case ``spec``, checked: the free ones
        (with bounds and scale), then the tied ones (``tie`` the path they take
        their value from).

        Parameters
        ----------
        spec : CaseSpec
            The case the parameters are paths into (its circuit decides which fields exist).

        Returns
        -------
        tuple of Parameter

        Raises
        ------
        ValueError
            An unknown or non-numeric path (or one a search refuses,
            :data:`hydrosize.specs.params.REFUSED`), reversed bounds, bounds
            outside the field's physical range, a start value outside its
            bounds, or a tie to a path that is not itself fitted with bounds;
            the message names the field.
        """
        free, tied = [], []
        for name, item in self.parameters.items():
            where = f"calibrate.parameters.{name}"
            if isinstance(item, str):
                if not item.startswith(TIE_PREFIX):
                    raise ValueError(f"{where}: write [lower, upper], {{bounds: [lower, upper], scale: log}} or "
                                     f"'same_as <other path>' (got {item!r})")
                tied.append((name, where, item[len(TIE_PREFIX):].strip()))
                continue
            bounds, scale = (item.bounds, item.scale) if isinstance(item, CalibrateBounds) else (item, None)
            free.append(parameter(spec, name, bounds, where=where, scale=scale, check_start=True))
        by_name = {p.name: p for p in free}
        by_path = {p.path: p for p in free}
        ties = []
        for name, where, target in tied:
            fitted = by_name.get(target) or by_path.get(target)
            if fitted is None:
                raise ValueError(f"{where}: tied to {target!r}, which is not a parameter fitted with bounds "
                                 f"here (fitted: {', '.join(by_name) or 'none'})")
            ties.append(parameter(spec, name, None, where=where, tie=fitted.path))
        _distinct_paths(free + ties, "calibrate.parameters")
        return tuple(free + ties)

    def check(self, spec):
        """Every check of :meth:`free_parameters` on the case ``spec``.

        Parameters
        ----------
        spec : CaseSpec
            The case to check the section against.

        Raises
        ------
        ValueError
            As :meth:`free_parameters`.
        """
        self.free_parameters(spec)
