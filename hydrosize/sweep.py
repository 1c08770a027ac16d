"""Sweeps: one stage run over a grid of spec overrides, in parallel, with
one artefact per point and a summary table.

>>> from hydrosize import load_case
>>> from hydrosize.sweep import SweepAxis, run_sweep
>>> case = load_case("configs/pocv_low_load.yaml")
>>> axes = [SweepAxis.parse("load.attached_mass_kg=0,41")]
>>> result = run_sweep(case, axes, "simulate", getfixture("tmp_path"))
>>> [o.status for o in result.outcomes]
['ok', 'ok']

Points run through one executor (:mod:`hydrosize.executors`): local
processes, or a Dask cluster. The workers compute and return results; this
process writes every artefact, so a remote cluster needs no shared disk. A
point that fails (a diverged simulation) is recorded in the summary with
its message; the others complete.
"""
from __future__ import annotations

import copy
import csv
import itertools
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from hydrosize.errors import SpecError, UserError
from hydrosize.specs import CaseSpec, LoadedCase, format_validation_error, parse_yaml_text
from hydrosize.specs.params import PathError, parts_of, set_value, value_at
from hydrosize.stages import stage as registered_stage

__all__ = ["GATE_OPERATORS", "Gate", "grid", "PointOutcome", "run_point", "run_sweep", "SweepAxis", "SweepPoint", "SweepResult", "UNIT_ENDINGS", "unit_of",
           "write_summary"]


@dataclass
class SweepAxis:
    """One ``--over`` axis: a dotted spec path and its values.

    Attributes
    ----------
    path : str
        The dotted spec path from the root (``load.attached_mass_kg``).
    values : list
        The values the axis takes, in the field's unit (as YAML scalars read them).
    """

    path: str
    values: list

    @classmethod
    def parse(cls, text: str) -> "SweepAxis":
        """Read ``section.field=v1,v2,...`` (values read as YAML scalars).

        Raises
        ------
        UserError
            The text is not of that form.
        """
        match = re.fullmatch(r"\s*([A-Za-z_][\w.]*)\s*=\s*(.+)", text)
        if not match:
            raise UserError(f"--over {text!r}: expected section.field=value1,value2,... "
                            "(e.g. load.attached_mass_kg=0,41,122,245,368)")
        values = [parse_yaml_text(f"v: {item.strip()}", "--over")["v"] for item in _top_level_split(match.group(2))]
        if any(v is None for v in values):
            raise UserError(f"--over {text!r}: an empty value")
        return cls(match.group(1), values)


def _top_level_split(text: str) -> list:
    """Split on commas outside brackets, so ``[0, 41],[245]`` is two values."""
    items, depth, current = [], 0, ""
    for char in text:
        depth += char in "[{"
        depth -= char in "]}"
        if char == "," and depth == 0:
            items.append(current)
            current = ""
        else:
            current += char
    return items + [current]


@dataclass
class SweepPoint:
    """One grid point: its name, overrides and validated spec.

    Attributes
    ----------
    name : str
        ``<field>-<value>`` per axis, joined by ``__`` (the last name of each path): the
        folder of its artefact.
    overrides : dict
        Dotted spec path -> the point's value.
    spec : CaseSpec
        The case with the overrides set, validated, named ``<case>__<name>``.
    """

    name: str
    overrides: dict
    spec: CaseSpec


@dataclass
class PointOutcome:
    """What one point gave: ``status`` "ok" or "failed", the stage's key
    numbers, the artefact written, or the failure message.

    Attributes
    ----------
    name : str
        The point's name (:attr:`SweepPoint.name`).
    overrides : dict
        Dotted spec path -> the point's value.
    status : {"ok", "failed"}
        "failed" also for a result that failed in part, or whose artefact could not be written.
    metrics : dict
        The result's key numbers by name (its ``metrics()``); empty where the stage failed.
    error : str
        The failure message(s), ``; ``-joined; empty for a point that passed.
    wall_time_s : float
        The point's run time, s (NaN where unknown).
    artefact : str or None
        The path of the artefact written; None where none was.
    """

    name: str
    overrides: dict
    status: str
    metrics: dict = field(default_factory=dict)
    error: str = ""
    wall_time_s: float = float("nan")
    artefact: Optional[str] = None


@dataclass
class SweepResult:
    """Every point's outcome and where the summary went.

    Attributes
    ----------
    stage : str
        The stage each point ran.
    outcomes : list of PointOutcome
        In the grid's order.
    summary_csv, summary_h5 : Path
        The summary table's files.
    wall_time_s : float
        The whole sweep's run time, s (points and writes).
    """

    stage: str
    outcomes: list
    summary_csv: Path
    summary_h5: Path
    wall_time_s: float

    @property
    def failed(self) -> list:
        """The outcomes that failed."""
        return [o for o in self.outcomes if o.status != "ok"]


# --require's comparisons, longest first (so "<=" is not read as "<").
GATE_OPERATORS = {"<=": np.less_equal, ">=": np.greater_equal, "==": np.equal, "!=": np.not_equal,
                  "<": np.less, ">": np.greater}


@dataclass(frozen=True)
class Gate:
    """A condition every point of a sweep must meet (``--require 'rms_jerk_m_s3 < 20'``): a CI gate.

    Attributes
    ----------
    column : str
        A summary column: a metric of the stage, an axis (its spec path) or ``wall_time_s``.
    operator : str
        One of :data:`GATE_OPERATORS`.
    limit : float
        The number the column is compared with.
    """

    column: str
    operator: str
    limit: float

    @classmethod
    def parse(cls, text: str) -> "Gate":
        """A gate from ``"COLUMN OP NUMBER"``.

        Parameters
        ----------
        text : str
            The ``--require`` option's value.

        Returns
        -------
        Gate

        Raises
        ------
        UserError
            Not of that form.
        """
        match = re.fullmatch(r"\s*([\w.]+)\s*(<=|>=|==|!=|<|>)\s*(\S+)\s*", text)
        try:
            if match is None:
                raise ValueError
            limit = float(match.group(3))
        except ValueError:
            raise UserError(f"--require {text!r}: expected 'COLUMN OP NUMBER', OP one of "
                            f"{' '.join(GATE_OPERATORS)} (e.g. 'rms_jerk_m_s3 < 20')") from None
        return cls(match.group(1), match.group(2), limit)

    def __str__(self) -> str:
        return f"{self.column} {self.operator} {self.limit:g}"

    def value(self, outcome: PointOutcome) -> float:
        """The point's value of :attr:`column` (NaN where the point has none: it failed).

        Parameters
        ----------
        outcome : PointOutcome
        """
        value = (outcome.metrics.get(self.column) if self.column in outcome.metrics
                 else outcome.overrides.get(self.column) if self.column in outcome.overrides
                 else outcome.wall_time_s if self.column == "wall_time_s" else None)
        try:
            return float(value)
        except (TypeError, ValueError):  # none, or a text axis
            return float("nan")

    def failing(self, outcomes) -> list:
        """The outcomes that do not meet the gate, each with its value: a failed point (no
        value) and a NaN never do.

        Parameters
        ----------
        outcomes : list of PointOutcome
            A sweep's points.

        Returns
        -------
        list of (PointOutcome, float)

        Raises
        ------
        UserError
            :attr:`column` is no column of the summary (the message lists them).
        """
        columns = {"wall_time_s"} | {name for o in outcomes for name in (*o.metrics, *o.overrides)}
        if self.column not in columns:
            raise UserError(f"--require {self}: no column {self.column!r} in the summary; columns: "
                            f"{', '.join(sorted(columns))}")
        values = [(outcome, self.value(outcome)) for outcome in outcomes]
        return [(o, v) for o, v in values if not (np.isfinite(v) and GATE_OPERATORS[self.operator](v, self.limit))]


# A metric's unit from its name's ending (names say their unit): the longest ending that matches.
UNIT_ENDINGS = {"_m_s3": "m/s^3", "_mm_s": "mm/s", "_m_s": "m/s", "_rad_s": "rad/s", "_pa": "Pa", "_s": "s",
                "_pct": "%", "_db": "dB", "_deg": "deg", "_kg": "kg"}


def unit_of(metric: str) -> str:
    """The unit a metric's name ends with (``crossover_rad_s`` -> ``rad/s``); ``"1"`` for none.

    Parameters
    ----------
    metric : str
        A metric's name (a sweep's summary column).

    Returns
    -------
    str
    """
    endings = [ending for ending in UNIT_ENDINGS if metric.endswith(ending)]
    return UNIT_ENDINGS[max(endings, key=len)] if endings else "1"


def _slug(value) -> str:
    return re.sub(r"[^\w.+-]", "_", str(value))


def grid(case_spec: CaseSpec, axes, case_name: str = "case") -> list:
    """The validated spec of every point of the grid (the product of the axes);
    each point's spec is named ``<case_name>__<point>``.

    Parameters
    ----------
    case_spec : CaseSpec
        The base case; it is not changed.
    axes : list of SweepAxis
        The axes, the first varying slowest.
    case_name : str, optional
        The prefix of each point's spec name; default ``"case"``.

    Raises
    ------
    UserError
        An axis names no field of the spec, a point does not validate
        (the message names the point and the field), or two points would have one
        name (one folder); nothing has run.
    """
    if any(axis.path == "parameter_set" for axis in axes):
        # A point starts from the resolved spec, every value explicit: another set would change its
        # label and none of its values.
        raise UserError("--over parameter_set: a parameter set cannot be an axis (the points start from the "
                        "resolved spec, whose values are all given); run one sweep per set, each spec naming it")
    for axis in axes:
        try:
            value_at(case_spec, axis.path)
        except PathError as error:
            raise UserError(f"--over {error}") from None
    base = case_spec.model_dump(mode="json")
    points = []
    for combination in itertools.product(*[axis.values for axis in axes]):
        overrides = {axis.path: value for axis, value in zip(axes, combination)}
        data = copy.deepcopy(base)
        for path, value in overrides.items():
            set_value(data, path, value)
        name = "__".join(f"{parts_of(path)[-1]}-{_slug(value)}" for path, value in overrides.items())
        data["name"] = f"{case_name}__{name}"
        try:
            spec = CaseSpec.model_validate(data)
        except Exception as error:  # pydantic ValidationError
            if hasattr(error, "errors"):
                raise SpecError(format_validation_error(error, f"sweep point {name}")) from None
            raise
        same = next((p for p in points if p.name == name), None)
        if same is not None:  # one folder for two points: the second would overwrite the first's artefact
            raise UserError(f"--over: the points {same.overrides} and {overrides} have one name, {name!r} (a value's "
                            f"characters other than letters, digits and . + - become _); give values that differ "
                            f"in those")
        points.append(SweepPoint(name, overrides, spec))
    return points


def run_point(task):
    """Run one ``(stage name, spec, base_dir)`` point (in a worker) and return
    ``(status, result or message, wall_time_s)``. Any failure of the point is returned
    as ``"failed"``, not raised, so the rest complete: a user-caused one (a diverged
    simulation) with its message, any other exception with its type and where it was
    raised (a bug: the message says so). A stop (Ctrl-C, SIGTERM) is not a failure and
    propagates. The sweep parallelises over points, so each point runs in one process.

    Parameters
    ----------
    task : tuple
        ``(stage name, CaseSpec, base folder)``.
    """
    name, spec, base_dir = task
    started = time.perf_counter()
    try:
        run = registered_stage(name).run_function()
        payload = run(LoadedCase(spec, Path(base_dir) / f"{spec.name}.yaml"), workers=1)
        return "ok", payload, time.perf_counter() - started
    except UserError as error:
        return "failed", str(error), time.perf_counter() - started
    except Exception as error:  # one point's bug is that point's failure (issue 29)
        return "failed", _unexpected(error), time.perf_counter() - started


def _unexpected(error: Exception) -> str:
    """One line for an exception that is no user error: its type, message and where it was raised."""
    import traceback

    frames = traceback.extract_tb(error.__traceback__)
    where = f" at {Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else ""
    return f"{type(error).__name__}: {error}{where} (a bug in hydrosize, not in the spec: please report it)"


def run_sweep(case, axes, stage: str, out_dir, executor=None, progress=None, resume: bool = False) -> SweepResult:
    """Run ``stage`` at every point of the grid, writing each point's artefact and the
    summary as each point finishes.

    A stop (Ctrl-C, SIGTERM) ends the sweep with the summary of the points that had
    finished written, and propagates; ``resume=True`` then runs only the points that
    are missing or failed.

    Parameters
    ----------
    case : LoadedCase
        The base case.
    axes : list of SweepAxis
        The grid: the product of the axes' values.
    stage : str
        What each point runs: a registered stage (:data:`hydrosize.stages.STAGES`).
    out_dir : path-like
        ``<out_dir>/<point>/`` gets each artefact; ``summary.csv`` and
        ``summary.h5`` the table.
    executor : executor, optional
        From :func:`hydrosize.executors.make_executor`; default serial.
    progress : callable, optional
        ``progress(done, total)`` as points finish.
    resume : bool
        Keep every point whose artefact in ``out_dir`` is complete, passed and of the
        point's own spec (read back for its row); run the others.

    Returns
    -------
    SweepResult
    """
    from hydrosize import interrupts
    from hydrosize.executors import SerialExecutor

    chosen = registered_stage(stage, "--stage")
    if chosen.section is not None:
        case.section(chosen.section, stage, chosen.docs)
    points = grid(case.spec, axes, case.name)
    executor = executor or SerialExecutor()
    out_dir = Path(out_dir)
    axis_paths = [axis.path for axis in axes]
    started = time.perf_counter()
    outcomes = [(_kept(point, out_dir / point.name / chosen.artefact, chosen) if resume else None)
                for point in points]
    todo = [i for i, outcome in enumerate(outcomes) if outcome is None]
    tasks = [(stage, points[i].spec, str(case.base_dir)) for i in todo]

    def summary():
        with interrupts.held():   # the summary whole, whatever signal comes
            return write_summary(out_dir, stage, [o for o in outcomes if o is not None], axis_paths)

    done = len(points) - len(todo)
    if progress is not None and done:
        progress(done, len(points))
    try:
        for k, result in executor.as_completed(run_point, tasks):
            i = todo[k]
            outcomes[i] = _outcome(points[i], result, out_dir, chosen)
            summary()
            done += 1
            if progress is not None:
                progress(done, len(points))
    except BaseException:   # a stop, or the pool lost: what finished is kept, then the stop goes on
        summary()
        raise
    csv_path, h5_path = summary()
    return SweepResult(stage, outcomes, csv_path, h5_path, time.perf_counter() - started)


def _outcome(point: SweepPoint, result, out_dir: Path, chosen) -> PointOutcome:
    """One point's row: its artefact written (a write that fails fails the point alone)."""
    if isinstance(result, BaseException):   # a task the cluster lost (distributed's KilledWorker)
        return PointOutcome(point.name, point.overrides, "failed", error=f"{type(result).__name__}: {result}")
    status, payload, wall = result
    if status != "ok":
        return PointOutcome(point.name, point.overrides, "failed", error=payload, wall_time_s=wall)
    from hydrosize import interrupts

    try:
        with interrupts.held():
            path = payload.write(out_dir / point.name / chosen.artefact)
    except (UserError, OSError) as error:  # this point's artefact; the summary keeps the rest
        return PointOutcome(point.name, point.overrides, "failed", error=f"cannot write its artefact: {error}",
                            wall_time_s=wall)
    # A result that failed in part (diverged closed-loop runs) is kept, and the point fails.
    failures = payload.failures()
    return PointOutcome(point.name, point.overrides, "failed" if failures else "ok", payload.metrics(),
                        error="; ".join(failures), wall_time_s=wall, artefact=str(path))


def _kept(point: SweepPoint, artefact: Path, chosen) -> Optional[PointOutcome]:
    """The outcome of a point an earlier run finished (``--resume``): its artefact there,
    readable, complete, passed and of this point's spec; None: run it."""
    if not artefact.is_file():
        return None
    try:
        result = chosen.result_type().read(artefact)
    except UserError:
        return None
    if (result.incomplete or result.failures()
            or result.spec.model_dump(mode="json") != point.spec.model_dump(mode="json")):
        return None
    return PointOutcome(point.name, point.overrides, "ok", result.metrics(), artefact=str(artefact))


def write_summary(out_dir, stage, outcomes, axis_paths):
    """Write ``summary.csv`` and ``summary.h5`` (``kind='sweep_summary'``) atomically.

    Parameters
    ----------
    out_dir : path-like
        The folder both go into.
    stage : str
        The stage the points ran (a root attribute of ``summary.h5``).
    outcomes : list of PointOutcome
        One row each, in order; their metrics are the columns.
    axis_paths : list of str
        The axes' dotted spec paths: a column each, every outcome's ``overrides`` holding them.

    Returns
    -------
    csv_path, h5_path : Path
    """
    import h5py

    from hydrosize.artefacts import atomic_path
    from hydrosize.artefacts.hdf5 import write_artefact

    out_dir = Path(out_dir)
    metric_names = sorted({name for o in outcomes for name in o.metrics})
    header = ["point", *axis_paths, "status", *metric_names, "wall_time_s", "error"]
    rows = [[o.name, *[o.overrides[p] for p in axis_paths], o.status,
             *[o.metrics.get(m, "") for m in metric_names], (f"{o.wall_time_s:.3f}" if np.isfinite(o.wall_time_s) else ""), o.error]
            for o in outcomes]
    csv_path = out_dir / "summary.csv"
    with atomic_path(csv_path) as tmp:
        with open(tmp, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(header)
            writer.writerows(rows)
    h5_path = out_dir / "summary.h5"

    def fill(f):
        text = h5py.string_dtype()
        f.create_dataset("point", data=np.array([o.name for o in outcomes], dtype=text))
        f.create_dataset("status", data=np.array([o.status for o in outcomes], dtype=text))
        f.create_dataset("error", data=np.array([o.error for o in outcomes], dtype=text))
        f.create_dataset("wall_time_s", data=[o.wall_time_s for o in outcomes]).attrs["units"] = "s"
        axes = f.create_group("axes")
        for path in axis_paths:
            values = [o.overrides[path] for o in outcomes]
            numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
            data = np.array(values, dtype=float) if numeric else np.array([str(v) for v in values], dtype=text)
            axes.create_dataset(path, data=data).attrs["units"] = "as the spec field"
        metrics = f.create_group("metrics")
        for name in metric_names:
            data = np.array([o.metrics.get(name, np.nan) for o in outcomes], dtype=float)
            metrics.create_dataset(name, data=data).attrs["units"] = unit_of(name)

    # Built in memory like every artefact, so a full disk fails the plain write, not HDF5.
    write_artefact(h5_path, "sweep_summary", "", fill, {"stage": stage})
    return csv_path, h5_path
