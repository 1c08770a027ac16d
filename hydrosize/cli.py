"""The ``hydrosize`` command line: thin; it loads, validates, calls the library, writes.

One command per registered stage (:data:`hydrosize.stages.STAGES`), all of
the same shape, and the orchestrators: ``sweep``, ``operating-map``,
``pipeline``, ``report``, ``validate``, ``schema``.
"""
from __future__ import annotations

import errno
import functools
import inspect
import json
import sys
import time
import warnings
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Optional

import typer

from hydrosize import __version__, interrupts
from hydrosize.errors import UserError
from hydrosize.interrupts import Interrupted, signal_name
from hydrosize.stages import BY_NAME, STAGES, Stage, section_of

__all__ = ["PIPELINE_HELP", "app", "main", "operating_map_command", "pipeline", "report", "run_stage_command",
           "schema", "sweep", "validate"]

# Markdown help: a docstring's paragraphs are reflowed, not broken where the source breaks them.
app = typer.Typer(
    add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, rich_markup_mode="markdown",
    help="Design pump-controlled single-rod hydraulic actuators from YAML case specs.")


def _version(value: bool):
    if value:
        typer.echo(f"hydrosize {__version__}")
        raise typer.Exit()


def _show_deprecation(message, category, filename, lineno, file=None, line=None):
    from hydrosize.specs import SpecDeprecationWarning

    if issubclass(category, SpecDeprecationWarning):
        typer.echo(f"warning: {message}", err=True)
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


_default_showwarning = warnings.showwarning


@app.callback()
def main(ctx: typer.Context, version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                                         help="Print the version and exit.")):
    """hydrosize: simulate, size, identify and control hydraulic actuators."""
    warnings.showwarning = _show_deprecation
    # The console script installed the signal handler as its first act (hydrosize/__init__.py);
    # a command run in-process (a test) gets it for the command.
    ctx.with_resource(interrupts.command())


def _interruptible(command):
    """A command's Ctrl-C and SIGTERM: an interrupt no part of the command
    caught ends it with one line and 128 + the signal's number, and a command
    that finished with a signal pending (one that came where nothing checks)
    does too, not with success."""
    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            command(*args, **kwargs)
        except Interrupted as stop:
            interrupts.settle()
            _acted_on()
            typer.echo(f"interrupted by {stop.name}", err=True)
            raise typer.Exit(code=stop.exit_code)
        except OSError as error:   # a figure, a summary, a ledger the disk would not take
            interrupts.settle()
            _os_error_exit(error, f"{error.filename}: cannot write it" if error.filename else "cannot write a file")
        except BaseException:
            interrupts.settle()  # the exit code is decided (typer.Exit, a bug's traceback)
            raise
        pending = interrupts.settle()
        if pending and not interrupts.acted_on():
            _acted_on()
            typer.echo(f"stopped by {signal_name(pending[0])} (the command had finished)", err=True)
            raise typer.Exit(code=128 + pending[0])
    return wrapper


def _acted_on():
    """Say the command has told what a signal did (its own line and exit code)."""
    interrupts.act_on()


def _fail(error: Exception):
    typer.echo(f"error: {error}", err=True)
    raise typer.Exit(code=2)


def _check_workers(workers: Optional[int]):
    """--workers: None (the spec's), a positive number of processes, or -1; a
    number above the cap is said once (the run uses the cap)."""
    from hydrosize.executors import MAX_WORKERS_VARIABLE, max_workers
    from hydrosize.specs import check_workers
    if workers is not None:
        try:
            check_workers(workers)
        except ValueError as error:
            raise UserError(f"--{error}") from None
        cap = max_workers()
        if workers > cap:
            typer.echo(f"note: --workers {workers} is more than the {cap} this machine runs at once; using {cap} "
                       f"({MAX_WORKERS_VARIABLE} raises the cap)", err=True)


def _load(spec: Path, stage: Optional[Stage] = None):
    from hydrosize.specs import load_case

    case = load_case(spec)
    if stage is not None:
        section_of(stage, case)
    return case


class _Progress:
    """``progress(done, total, detail)`` for every stage: the first call
    (``done == 0``) announces the work as a line on stdout; later calls
    redraw one line on a terminal's stderr (silent with --quiet or off a terminal)."""

    def __init__(self, label: str, quiet: bool):
        self.label = label
        self.enabled = not quiet and sys.stderr.isatty()
        self.started = time.perf_counter()
        self.drawn = False

    def __call__(self, done, total, detail=""):
        if done == 0:
            typer.echo(detail)
            sys.stdout.flush()
            return
        if self.enabled:
            of = f"/{total}" if total else ""
            elapsed = time.perf_counter() - self.started
            sys.stderr.write(f"\r{self.label}: {done}{of} {detail}, {elapsed:.0f} s   ")
            sys.stderr.flush()
            self.drawn = True

    def close(self):
        if self.drawn:
            sys.stderr.write("\n")
            self.drawn = False


def _stops_softly(*stages: Stage):
    """For stages that can stop softly (optimize): the first Ctrl-C or SIGTERM
    finishes the work in hand, saves it and stops; a second one stops at once,
    saving nothing (:mod:`hydrosize.interrupts`)."""
    from hydrosize.stages import attribute

    hooks = [attribute(s.stop) for s in stages if s.stop is not None]
    return interrupts.deferred(*hooks) if hooks else nullcontext()


@contextmanager
def _signals_held():
    """Hold Ctrl-C and SIGTERM while files are written: the signals that come are
    recorded (the yielded list) and acted on after, so an artefact is never cut off
    half-way (a SIGTERM during optimize's final write once lost the finished search)."""
    with interrupts.command(), interrupts.held():
        yield interrupts.record()


def _exit_if_signalled(received, path):
    """After a complete write: a signal that came during the run's last part or the write
    ends the command with 128 + its number, saying the artefact is whole."""
    if received:
        _acted_on()
        name = signal_name(received[0])
        typer.echo(f"stopped by {name} after the run had finished; {path} was written completely", err=True)
        raise typer.Exit(code=128 + received[0])


# Errors of the path the user gave (exit 2); any other of the system (a full disk, a quota, a
# read-only file system) is the environment's, after the run (exit 1).
BAD_PATH_ERRNOS = (errno.ENAMETOOLONG, errno.ENOTDIR, errno.EISDIR, errno.EINVAL, errno.ELOOP)


def _os_error_exit(error: OSError, what: str):
    """One line for an error of the file system, and its exit code (2: the path; 1: the system)."""
    typer.echo(f"error: {what}: {error.strerror or error}"
               + (" (nothing was replaced)" if error.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS) else ""),
               err=True)
    raise typer.Exit(code=2 if error.errno in BAD_PATH_ERRNOS else 1)


def _write(result, path: Path) -> Path:
    try:
        return result.write(path)
    except OSError as error:
        _os_error_exit(error, f"{path}: cannot write the artefact")


def _output_option(case, out: Optional[Path]) -> str:
    """What set the output path, for a message: the option, the spec's field, or the default."""
    if out:
        return "--out"
    return "output.directory" if case.spec.output.directory else "output folder"


def _preflight(case, stage_names, path: Path, option: str, folder: bool = False):
    """Refuse, before any work, an output path that cannot be written and runs that cannot fit in memory."""
    from hydrosize import preflight

    preflight.check_output_path(path, option, folder=folder)
    for name in stage_names:
        preflight.check_memory(case, BY_NAME[name])


def run_stage_command(stage: Stage, spec: Path, out: Optional[Path] = None, plot: bool = False,
                      workers: Optional[int] = None, quiet: bool = False, resume: bool = False,
                      inputs: Optional[dict] = None):
    """Everything a stage's command does: load, check, run, write, plot, report, exit code.

    Parameters
    ----------
    stage : Stage
        The registry entry of the command.
    spec : Path
        The case spec (YAML).
    out : Path, optional
        The artefact's path (default ``runs/<case>/<artefact>``).
    plot : bool
        Also write the stage's figures beside the artefact.
    workers : int, optional
        Worker processes (None: the stage's default; -1: every core).
    quiet : bool
        No progress display.
    resume : bool
        Carry on the interrupted run saved at ``out`` (a stage with a ``resume`` entry).
    inputs : dict of str -> Path, optional
        Upstream stage name -> the artefact its option named (``--optimize PATH``).
    """
    progress = _Progress(stage.name, quiet)
    try:
        case = _load(spec, stage)
        _check_workers(workers)
        path = Path(out) if out else case.output_dir() / stage.artefact
        _preflight(case, [stage.name], path, _output_option(case, out))
        extra = {}
        if resume:
            from hydrosize.stages import attribute
            extra["resume"] = attribute(stage.resume)(path, case.spec)
        interrupts.check()  # a signal during start-up: nothing has run
        with _stops_softly(stage):
            result = stage.run_function()(case, workers=workers, progress=progress, inputs=inputs or None, **extra)
        progress.close()
        with interrupts.held():
            _write(result, path)
        # A stop asked for once the search had finished (its final simulations) ends the command too.
        signalled = interrupts.received()
    except UserError as error:
        progress.close()
        _fail(error)
    except (Interrupted, KeyboardInterrupt) as stop:  # KeyboardInterrupt: a stage's own, in-process
        progress.close()
        _acted_on()
        signum = getattr(stop, "signum", None) or (interrupts.received() or [2])[0]
        typer.echo(f"interrupted by {signal_name(signum)} before the run had finished; nothing written", err=True)
        raise typer.Exit(code=128 + signum)
    typer.echo(f"wrote {path}")
    if result.incomplete:
        _acted_on()
        for line in result.failures():
            typer.echo(line, err=True)
        raise typer.Exit(code=128 + (signalled or [2])[0])
    _exit_if_signalled(signalled, path)
    if plot:
        for figure in result.save_figures(path):
            typer.echo(f"wrote {figure}")
    for line in result.summary():
        typer.echo(line)
    failures = result.failures()
    for line in failures:
        typer.echo(line, err=True)
    if failures:
        raise typer.Exit(code=1)


PIPELINE_HELP = ("Run the chain " + " -> ".join(s.name for s in STAGES if s.in_pipeline) + " on one case into "
                 "`runs/<case>/`, skipping every stage whose spec sections and input artefacts are unchanged; each "
                 "stage takes the artefacts of the ones before it.")


def _input_option(name: str) -> str:
    return "input_" + name.replace("-", "_")


def _stage_command(stage: Stage):
    """The command of one registered stage, its options read off the registry."""
    P = inspect.Parameter
    section = f" with a {stage.section} section" if stage.section else ""
    parameters = [
        P("spec", P.POSITIONAL_OR_KEYWORD, annotation=Path,
          default=typer.Argument(..., help=f"Case spec (YAML){section}.")),
        P("out", P.KEYWORD_ONLY, annotation=Optional[Path],
          default=typer.Option(None, "--out", help=f"Artefact path; default `runs/<case>/{stage.artefact}`.")),
        P("plot", P.KEYWORD_ONLY, annotation=bool,
          default=typer.Option(False, "--plot", help="Also write the figures (PNG) beside the artefact.")),
        P("quiet", P.KEYWORD_ONLY, annotation=bool,
          default=typer.Option(False, "--quiet", help="No progress display.")),
    ]
    if stage.parallel:
        parameters.append(P("workers", P.KEYWORD_ONLY, annotation=Optional[int], default=typer.Option(
            None, "--workers", help="Worker processes (-1: every core); default the spec's.")))
    for upstream in stage.inputs:
        names = [f"--{upstream}"] + (["--qft"] if upstream == "qft-design" else [])
        parameters.append(P(_input_option(upstream), P.KEYWORD_ONLY, annotation=Optional[Path], default=typer.Option(
            None, *names, help=f"Take this {BY_NAME[upstream].artefact} ({upstream}) as input.")))
    if stage.resume:
        parameters.append(P("resume", P.KEYWORD_ONLY, annotation=bool, default=typer.Option(
            False, "--resume", help="Carry on an interrupted run from its artefact.")))

    def command(spec, **options):
        inputs = {name: options.pop(_input_option(name)) for name in stage.inputs}
        run_stage_command(stage, spec, inputs={k: v for k, v in inputs.items() if v is not None}, **options)

    command.__signature__ = inspect.Signature(parameters)
    command.__doc__ = stage.help
    command.__name__ = stage.name.replace("-", "_")
    return command


for _stage in STAGES:
    app.command(name=_stage.name)(_interruptible(_stage_command(_stage)))


@app.command()
@_interruptible
def sweep(
    spec: Path = typer.Argument(..., help="Base case spec (YAML)."),
    over: list[str] = typer.Option(..., "--over", help="section.field=v1,v2,... (repeat for a grid)."),
    stage: str = typer.Option("simulate", "--stage", help="What each point runs: " + ", ".join(BY_NAME) + "."),
    out: Optional[Path] = typer.Option(None, "--out", help="Folder; default `runs/<case>/sweep-<stage>`."),
    workers: int = typer.Option(-1, "--workers", help="Local worker processes (-1: every core)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address, tcp://host:port."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress display."),
    resume: bool = typer.Option(False, "--resume", help="Keep the points the folder already holds (finished, "
                                                        "passed, of the same spec); run only the missing and failed."),
    require: Optional[list[str]] = typer.Option(
        None, "--require", help="A condition every point must meet, 'COLUMN OP NUMBER' (a summary column; OP one "
                                "of < <= > >= == !=), e.g. 'rms_jerk_m_s3 < 20'; repeat for several. One unmet: exit 1."),
):
    """Run one stage over a grid of spec values in parallel: an artefact per point, summary.csv and
    summary.h5, each written as a point finishes. A failed point is recorded and the rest complete;
    the exit code is then 1, as it is when a point misses a --require condition (a CI gate).
    Ctrl-C or SIGTERM keeps the finished points (--resume runs the rest)."""
    from hydrosize.executors import make_executor
    from hydrosize.sweep import Gate, SweepAxis, grid, run_sweep

    progress = _Progress(f"{stage} sweep", quiet)
    try:
        case = _load(spec)
        axes = [SweepAxis.parse(text) for text in over]
        gates = [Gate.parse(text) for text in require or []]
        points = grid(case.spec, axes, case.name)  # every point validates before anything runs
        _check_workers(workers)
        folder = out or case.output_dir() / f"sweep-{stage}"
        _preflight(case, [], folder, _output_option(case, out), folder=True)
        _preflight_points(case, points, stage)
        executor = make_executor(workers, scheduler)
    except UserError as error:
        _fail(error)
    try:
        result = run_sweep(case, axes, stage, folder, executor, progress, resume=resume)
    except UserError as error:
        _fail(error)
    except Interrupted as stop:
        progress.close()
        _acted_on()
        finished = _summary_rows(folder / "summary.csv")
        typer.echo(f"interrupted by {stop.name}: {finished} of {len(points)} points finished, their summary in "
                   f"{folder / 'summary.csv'}; --resume runs the rest", err=True)
        raise typer.Exit(code=stop.exit_code)
    finally:
        executor.close()
        progress.close()
    for outcome in result.outcomes:
        detail = ", ".join(f"{k} {v:.4g}" for k, v in outcome.metrics.items()) or outcome.error.splitlines()[0]
        typer.echo(f"  {outcome.status:6s} {outcome.name}: {detail}")
    typer.echo(f"wrote {result.summary_csv} and {result.summary_h5} "
               f"({len(result.outcomes)} points in {result.wall_time_s:.1f} s)")
    unmet = 0
    for gate in gates:
        try:
            failing = gate.failing(result.outcomes)
        except UserError as error:
            _fail(error)
        unmet += bool(failing)
        verdict = "met by every point" if not failing else f"not met by {len(failing)} of {len(result.outcomes)}: " + \
            ", ".join(f"{o.name} ({'failed' if o.status != 'ok' else f'{v:.4g}'})" for o, v in failing)
        typer.echo(f"require {gate}: {verdict}", err=bool(failing))
    if result.failed:
        typer.echo(f"{len(result.failed)} of {len(result.outcomes)} points failed", err=True)
    if result.failed or unmet:
        raise typer.Exit(code=1)


def _summary_rows(path: Path) -> int:
    """The points a sweep's ``summary.csv`` holds (0 if there is none)."""
    import csv

    try:
        with open(path, encoding="utf-8", newline="") as handle:
            return max(0, sum(1 for row in csv.reader(handle) if row) - 1)
    except OSError:
        return 0


def _preflight_points(case, points, stage: str):
    """Every sweep point's runs against the memory one may take (an axis may shorten the step)."""
    from hydrosize import preflight
    from hydrosize.specs import LoadedCase

    if stage not in BY_NAME:
        return  # run_sweep names the unknown stage
    for point in points:
        try:
            preflight.check_memory(LoadedCase(point.spec, case.path), BY_NAME[stage])
        except UserError as error:
            raise UserError(f"sweep point {point.name}: {error}") from None


def _floats(text: str, option: str) -> list:
    try:
        values = [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        raise UserError(f"{option} {text!r}: expected comma-separated numbers") from None
    if not values:
        raise UserError(f"{option}: give at least one value")
    return values


@app.command(name="operating-map")
@_interruptible
def operating_map_command(
    specs: list[Path] = typer.Argument(..., help="One case spec per circuit to map (e.g. a pocv and a cbv case)."),
    loads: str = typer.Option("0,41,122,245,368", "--loads", help="Attached masses, kg."),
    velocities: str = typer.Option("-0.045,-0.03,-0.015,0.015,0.03,0.045", "--velocities",
                                   help="Reference velocities, m/s (negative: retraction)."),
    out: Path = typer.Option(Path("runs/operating_map/operating_map.h5"), "--out", help="Artefact path."),
    plot: bool = typer.Option(False, "--plot", help="Also write the map figure beside the artefact."),
    workers: int = typer.Option(-1, "--workers", help="Worker processes (-1: every core)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address, tcp://host:port."),
):
    """Map where the open-loop circuit oscillates over load x velocity, one map per spec
    (the POCV switching regions of section 6.3)."""
    from hydrosize.executors import make_executor
    from hydrosize.opmap import map_operating_points

    try:
        cases = [_load(path) for path in specs]
        masses = _floats(loads, "--loads")
        speeds = _floats(velocities, "--velocities")
        if any(m < 0 for m in masses) or any(v == 0 for v in speeds):
            raise UserError("--loads must be >= 0 kg and --velocities non-zero")
        _check_workers(workers)
        _preflight(None, [], out, "--out")
        executor = make_executor(workers, scheduler)
    except UserError as error:
        _fail(error)
    try:
        result = map_operating_points(cases, masses, speeds, executor=executor)
        _write(result, out)
    except UserError as error:
        _fail(error)
    finally:
        executor.close()
    typer.echo(f"wrote {out}")
    if plot:
        for figure in result.save_figures(out):
            typer.echo(f"wrote {figure}")
    for line in result.summary():
        typer.echo(line)


@app.command(help=PIPELINE_HELP)
@_interruptible
def pipeline(
    spec: Path = typer.Argument(..., help="Case spec (YAML) with the sections of the stages to run."),
    stages: Optional[str] = typer.Option(None, "--stages", help="Comma-separated subset, e.g. optimize,closed-loop."),
    force: bool = typer.Option(False, "--force", help="Rerun every stage, even those up to date."),
    plot: bool = typer.Option(False, "--plot", help="Write each stage's figures beside its artefact."),
):
    """The chain on one case, rerun incrementally (help: PIPELINE_HELP, built from the registry)."""
    from hydrosize.pipeline import chosen_stages, run_pipeline

    try:
        case = _load(spec)
        chosen = [s.strip() for s in stages.split(",") if s.strip()] if stages else None
        _preflight(case, [s.name for s in chosen_stages(case, chosen)], case.output_dir(),
                   _output_option(case, None), folder=True)
        interrupts.check()  # a signal during start-up: nothing has run
        with _stops_softly(*STAGES):
            result = run_pipeline(case, chosen, force, plot=plot, stop_requested=lambda: bool(interrupts.received()),
                                  report=lambda o: typer.echo(f"{o.stage:12s} {o.action:8s} {o.artefact}  {o.detail}"))
    except UserError as error:
        _fail(error)
    except (Interrupted, KeyboardInterrupt) as stop:  # KeyboardInterrupt: the chain's stop
        _acted_on()
        signum = getattr(stop, "signum", None) or (interrupts.received() or [2])[0]
        typer.echo(f"interrupted by {signal_name(signum)}; the stages that finished are kept", err=True)
        raise typer.Exit(code=128 + signum)
    typer.echo(f"{case.name}: {len(result.ran)} stage(s) ran, {len(result.outcomes) - len(result.ran)} up to date")
    for line in result.failures:
        typer.echo(line, err=True)
    if result.failures:
        raise typer.Exit(code=1)


@app.command()
@_interruptible
def report(spec: Path = typer.Argument(..., help="Case spec (YAML) whose artefacts to report on.")):
    """Write `runs/<case>/report.md`: every stage's key numbers and figures."""
    from hydrosize.report import write_report

    try:
        case = _load(spec)
        path = write_report(case.output_dir(), case.name)
    except UserError as error:
        _fail(error)
    typer.echo(f"wrote {path}")


def _check_named_files(case):
    """The data files a spec names must be there: a CSV command (read, as a run would),
    rig records of calibrate and identify.measured. (An identify.h5 or qft.h5 it names may
    be made by the pipeline first, so those are checked when a stage reads them.)"""
    from hydrosize.sim import signals

    spec = case.spec
    if spec.signal.kind == "csv":
        signals.duration_s(spec.signal, case.base_dir)
    named = []
    if spec.calibrate is not None:
        named += [(f"calibrate.records[{i}].path", r.path) for i, r in enumerate(spec.calibrate.records)]
    if spec.identify is not None and spec.identify.measured is not None:
        named += [(f"identify.measured.files[{i}].path", f.path) for i, f in enumerate(spec.identify.measured.files)]
    for field, value in named:
        path = Path(value) if Path(value).is_absolute() else case.base_dir / value
        if not path.is_file():
            raise UserError(f"{case.path}: {field}: {path}: file not found")


@app.command()
@_interruptible
def validate(spec: Path = typer.Argument(..., help="Case spec (YAML).")):
    """Check a spec and print it resolved, with every default filled in."""
    try:
        case = _load(spec)
        _check_named_files(case)
    except UserError as error:
        _fail(error)
    import yaml

    data = case.spec.model_dump(mode="json")
    # The solver's defaults depend on the configuration: show the ones in force.
    data["solver"].update(method=case.spec.method, step_s=case.spec.step_s, rtol=case.spec.rtol)
    typer.echo(f"# {spec}: valid; resolved with every default")
    typer.echo(yaml.safe_dump(data, sort_keys=False), nl=False)


@app.command()
@_interruptible
def schema():
    """Print the JSON schema of the case spec (for editors' YAML completion)."""
    from hydrosize.specs import case_json_schema

    json.dump(case_json_schema(), sys.stdout, indent=2)
    typer.echo()
