"""The ``hydrosize`` command line: thin; it loads, validates, calls the library, writes."""
from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from hydrosize import __version__
from hydrosize.errors import UserError

app = typer.Typer(
    add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
    help="Design pump-controlled single-rod hydraulic actuators from YAML case specs.")


def _version(value: bool):
    if value:
        typer.echo(f"hydrosize {__version__}")
        raise typer.Exit()


@app.callback()
def main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                      help="Print the version and exit.")):
    """hydrosize: simulate, and later size, identify and control, hydraulic actuators."""


def _check_workers(workers: Optional[int]):
    """--workers: None (the spec's), a positive number of processes, or -1."""
    from hydrosize.specs import check_workers
    if workers is not None:
        try:
            check_workers(workers)
        except ValueError as error:
            raise UserError(f"--{error}") from None


def _fail(error: Exception):
    typer.echo(f"error: {error}", err=True)
    raise typer.Exit(code=2)


@app.command()
def simulate(
    spec: Path = typer.Argument(..., help="Case spec (YAML)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Artefact path; default runs/<spec stem>/sim.h5."),
    plot: bool = typer.Option(False, "--plot", help="Also write a PNG figure beside the artefact."),
):
    """Simulate a case on the nonlinear circuit and write a simulation artefact."""
    from hydrosize.artefacts import write_simulation
    from hydrosize.simulation import simulate as run
    from hydrosize.specs import load_case

    try:
        case = load_case(spec)
        result = run(case)
    except UserError as error:
        _fail(error)
    path = out or case.output_dir() / "sim.h5"
    write_simulation(path, result, case.spec)
    typer.echo(f"wrote {path}")
    if plot:
        from hydrosize.plots import plot_simulation
        figure = plot_simulation(result, Path(path).with_suffix(".png"),
                                 title=f"{case.name}: configuration {result.configuration}, "
                                       f"{case.spec.load.attached_mass_kg:g} kg")
        typer.echo(f"wrote {figure}")
    simulated = result.t[-1]
    typer.echo(f"RMS jerk {result.rms_jerk:.4g} m/s^3; {simulated:g} s simulated in "
               f"{result.wall_time_s:.3g} s ({simulated / result.wall_time_s:.0f}x real time)")


class _Progress:
    """A one-line progress display on a terminal's stderr; silent otherwise."""

    def __init__(self, method: str, quiet: bool):
        self.method = method
        self.enabled = not quiet and sys.stderr.isatty()
        self.started = time.perf_counter()

    def __call__(self, nfev, best, stage):
        if self.enabled:
            elapsed = time.perf_counter() - self.started
            sys.stderr.write(f"\r{self.method}: {nfev} evaluations, best {best:.5g} m/s^3, "
                             f"stage {stage + 1}, {elapsed:.0f} s   ")
            sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")


def _stop_softly(signum, frame):
    """First Ctrl-C or SIGTERM: finish the evaluation in hand, save, stop.
    A second Ctrl-C stops at once, saving nothing."""
    from hydrosize.optimize.evaluator import request_stop

    request_stop()
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _resumable(path: Path, spec):
    """The interrupted run stored at ``path``, checked to be this spec's."""
    from hydrosize.artefacts import read_optimization_history
    from hydrosize.specs import parse_yaml_text

    names, previous, _ = read_optimization_history(path)
    with h5py_file(path) as f:
        stored = parse_yaml_text(f.attrs["spec_yaml"], str(path))
    current = spec.model_dump(mode="json")
    for data in (stored, current):  # the worker count does not change the answer
        (data.get("optimize") or {}).pop("workers", None)
    if stored != current:
        raise UserError(f"{path}: was written for a different spec; --resume needs the same case and "
                        f"optimize settings (only optimize.workers may change)")
    if not previous.incomplete:
        raise UserError(f"{path}: the run it holds is complete; nothing to resume")
    return previous


def h5py_file(path):
    """Open an HDF5 file for reading (imported late: h5py is slow to import)."""
    import h5py
    return h5py.File(path, "r")


@app.command()
def optimize(
    spec: Path = typer.Argument(..., help="Case spec (YAML) with an optimize section."),
    out: Optional[Path] = typer.Option(None, "--out", help="Artefact path; default runs/<spec stem>/optimize.h5."),
    plot: bool = typer.Option(False, "--plot", help="Also write the figures beside the artefact."),
    resume: bool = typer.Option(False, "--resume", help="Carry on an interrupted run from its artefact."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Worker processes (-1: every core); default the spec's."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress display."),
):
    """Size the valves: minimise RMS jerk over the free circuit parameters (MNM or PSO).

    Writes optimize.h5 and the optimised circuit as a case spec,
    optimised.yaml. Ctrl-C or SIGTERM saves the best so far, marked
    incomplete; --resume carries on to the answer an uninterrupted run gives.
    """
    from hydrosize.artefacts import write_optimization
    from hydrosize.optimize.sizing import size_valves
    from hydrosize.specs import load_case

    try:
        case = load_case(spec)
        if case.spec.optimize is None:
            raise UserError(f"{spec}: no optimize section; add one (see docs/optimize.md)")
        _check_workers(workers)
        path = out or case.output_dir() / "optimize.h5"
        previous = _resumable(path, case.spec) if resume else None
    except UserError as error:
        _fail(error)
    settings = case.spec.optimize
    progress = _Progress(settings.method, quiet)

    def announce(problem, baseline_objective):
        typer.echo(f"optimizing {len(problem.names)} parameters of {case.name} by {settings.method} "
                   f"from a baseline RMS jerk of {baseline_objective:.5g} m/s^3"
                   + (f", resuming after {previous.nfev} evaluations" if previous else ""))
        sys.stdout.flush()

    handlers = {number: signal.signal(number, _stop_softly) for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        sized = size_valves(case, workers=workers, resume=previous, progress=progress, announce=announce)
    except KeyboardInterrupt:
        typer.echo("interrupted before the search began; nothing written", err=True)
        raise typer.Exit(code=130)
    finally:
        for number, handler in handlers.items():
            signal.signal(number, handler)
        progress.close()
    result = sized.result
    write_optimization(path, sized, case.spec.to_yaml())
    typer.echo(f"wrote {path}")
    if result.incomplete:
        typer.echo(f"interrupted after {result.nfev} evaluations: best so far {result.fun:.5g} m/s^3 "
                   f"saved as incomplete; rerun with --resume to carry on", err=True)
        raise typer.Exit(code=130)
    spec_path = path.with_name("optimised.yaml")
    from hydrosize.artefacts import atomic_path
    with atomic_path(spec_path) as tmp:
        tmp.write_text(f"# Optimised by hydrosize optimize from {spec} ({result.method}, "
                       f"{result.nfev} evaluations)\n" + sized.optimised_spec.to_yaml())
    typer.echo(f"wrote {spec_path}")
    if plot:
        from hydrosize.plots import plot_optimization
        for figure in plot_optimization(path, path.with_suffix("")):
            typer.echo(f"wrote {figure}")
    typer.echo(f"{result.method}: RMS jerk {sized.baseline_objective:.5g} -> {result.fun:.5g} m/s^3 "
               f"(ratio {sized.improvement_ratio:.3f}) after {result.nfev} evaluations in "
               f"{result.wall_time_s:.1f} s; {result.message}")
    for name, value in sized.best_parameters.items():
        typer.echo(f"  {name} = {value:.6g}")


class _CaseProgress:
    """A one-line progress bar of finished experiments on a terminal's stderr; silent otherwise."""

    def __init__(self, quiet: bool):
        self.enabled = not quiet and sys.stderr.isatty()
        self.started = time.perf_counter()

    def __call__(self, done, total, name):
        if self.enabled:
            width = 24
            filled = int(width * done / max(total, 1))
            elapsed = time.perf_counter() - self.started
            sys.stderr.write(f"\ridentify: [{'#' * filled}{'.' * (width - filled)}] {done}/{total} "
                             f"({name}), {elapsed:.0f} s   ")
            sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")


@app.command()
def identify(
    spec: Path = typer.Argument(..., help="Case spec (YAML) with an identify section."),
    out: Optional[Path] = typer.Option(None, "--out", help="Artefact path; default runs/<spec stem>/identify.h5."),
    plot: bool = typer.Option(False, "--plot", help="Also write the figures beside the artefact."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Worker processes (-1: every core); default the spec's."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress display."),
):
    """Identify the plant family: chirp experiments (model grid or measured records),
    frequency responses with coherence, transfer-function fits, time-domain checks.

    Writes identify.h5 with every case and the family for qft-design.
    """
    from hydrosize.artefacts import write_identification
    from hydrosize.identify.pipeline import identify as run
    from hydrosize.specs import load_case

    progress = _CaseProgress(quiet)
    try:
        case = load_case(spec)
        if case.spec.identify is None:
            raise UserError(f"{spec}: no identify section; add one (see docs/identify.md)")
        _check_workers(workers)
        result = run(case, workers=workers, progress=progress)
    except UserError as error:
        progress.close()
        _fail(error)
    progress.close()
    path = out or case.output_dir() / "identify.h5"
    write_identification(path, result, case.spec.to_yaml())
    typer.echo(f"wrote {path}")
    if plot:
        from hydrosize.plots import plot_identification
        for figure in plot_identification(result, Path(path).with_suffix("")):
            typer.echo(f"wrote {figure}")
    typer.echo(f"{len(result.cases)} cases ({result.source}) in {result.wall_time_s:.1f} s; "
               f"family of {len(result.family.case_names)} plants")
    for c in result.cases:
        if c.fit is None:
            typer.echo(f"  {c.name:24s} FLAGGED: {'; '.join(c.flags)}")
            continue
        loose = [n for n, bad in zip(c.fit.names, c.fit.insensitive) if bad]
        text = f"  {c.name:24s} J {c.fit.cost:7.3g}  TIC {c.check.tic:5.3f}  points {c.fit.n_points:3d}"
        if loose:
            text += f"  not determined: {', '.join(loose)}"
        if c.flags:
            text += f"  FLAGGED: {'; '.join(c.flags)}"
        typer.echo(text)
    for name, (low, high) in result.family.ranges.items():
        typer.echo(f"  {name}: {low:.5g} .. {high:.5g}")


@app.command()
def sweep(
    spec: Path = typer.Argument(..., help="Base case spec (YAML)."),
    over: list[str] = typer.Option(..., "--over", help="section.field=v1,v2,... (repeat for a grid)."),
    stage: str = typer.Option("simulate", "--stage", help="What each point runs: simulate, optimize, identify or closed-loop."),
    out: Optional[Path] = typer.Option(None, "--out", help="Folder; default runs/<spec stem>/sweep-<stage>."),
    workers: int = typer.Option(-1, "--workers", help="Local worker processes (-1: every core)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address, tcp://host:port."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress display."),
):
    """Run one stage over a grid of spec values in parallel: one artefact per
    point, plus summary.csv and summary.h5. A failed point is recorded and
    the rest complete; the exit code is then 1."""
    from hydrosize.executors import make_executor
    from hydrosize.specs import load_case
    from hydrosize.sweep import SweepAxis, grid, run_sweep

    try:
        case = load_case(spec)
        axes = [SweepAxis.parse(text) for text in over]
        grid(case.spec, axes, case.name)  # every point validates before anything runs
        _check_workers(workers)
        executor = make_executor(workers, scheduler)
    except UserError as error:
        _fail(error)
    folder = out or case.output_dir() / f"sweep-{stage}"
    show = not quiet and sys.stderr.isatty()

    def progress(done, total):
        if show:
            sys.stderr.write(f"\r{stage} sweep: {done}/{total} points   ")

    try:
        result = run_sweep(case, axes, stage, folder, executor, progress)
    except UserError as error:
        _fail(error)
    finally:
        executor.close()
    if show:
        sys.stderr.write("\n")
    for outcome in result.outcomes:
        detail = ", ".join(f"{k} {v:.4g}" for k, v in outcome.metrics.items()) or outcome.error.splitlines()[0]
        typer.echo(f"  {outcome.status:6s} {outcome.name}: {detail}")
    typer.echo(f"wrote {result.summary_csv} and {result.summary_h5} "
               f"({len(result.outcomes)} points in {result.wall_time_s:.1f} s)")
    if result.failed:
        typer.echo(f"{len(result.failed)} of {len(result.outcomes)} points failed", err=True)
        raise typer.Exit(code=1)


def _floats(text: str, option: str) -> list:
    try:
        values = [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        raise UserError(f"{option} {text!r}: expected comma-separated numbers") from None
    if not values:
        raise UserError(f"{option}: give at least one value")
    return values


@app.command(name="operating-map")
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
    """Map where the open-loop circuit oscillates over load x velocity, one
    map per spec (the POCV switching regions of section 6.3)."""
    from hydrosize.artefacts import write_operating_map
    from hydrosize.executors import make_executor
    from hydrosize.opmap import operating_map
    from hydrosize.specs import load_case

    try:
        cases = [load_case(path) for path in specs]
        masses = _floats(loads, "--loads")
        speeds = _floats(velocities, "--velocities")
        if any(m < 0 for m in masses) or any(v == 0 for v in speeds):
            raise UserError("--loads must be >= 0 kg and --velocities non-zero")
        _check_workers(workers)
        executor = make_executor(workers, scheduler)
    except UserError as error:
        _fail(error)
    try:
        maps = [operating_map(case, masses, speeds, executor=executor) for case in cases]
    except UserError as error:
        _fail(error)
    finally:
        executor.close()
    write_operating_map(out, maps, [case.spec for case in cases])
    typer.echo(f"wrote {out}")
    if plot:
        from hydrosize.plots import plot_operating_maps
        typer.echo(f"wrote {plot_operating_maps(maps, Path(out).with_suffix('.png'))}")
    for m in maps:
        cells = [f"{m.loads_kg[i]:g} kg at {m.velocities_m_s[j]:+g} m/s" for i, j in zip(*np.nonzero(m.oscillates))]
        typer.echo(f"{m.name} (configuration {m.configuration}): oscillates at "
                   + (", ".join(cells) if cells else "no point of the grid"))


@app.command(name="closed-loop")
def closed_loop_command(
    spec: Path = typer.Argument(..., help="Case spec (YAML) with a closed_loop section."),
    out: Optional[Path] = typer.Option(None, "--out", help="Artefact path; default runs/<spec stem>/closed_loop.h5."),
    plot: bool = typer.Option(False, "--plot", help="Also write the figure beside the artefact."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Worker processes (-1: every core); default the spec's."),
    qft: Optional[Path] = typer.Option(None, "--qft", help="Take C(s) and F(s) from this qft.h5."),
):
    """Run the sampled controller and prefilter on the nonlinear circuit:
    every reference step at every load, with step-response metrics."""
    from hydrosize.artefacts import write_closed_loop
    from hydrosize.closedloop.run import run_closed_loop
    from hydrosize.specs import load_case

    try:
        case = load_case(spec)
        if case.spec.closed_loop is None:
            raise UserError(f"{spec}: no closed_loop section; add one (see docs/closed-loop.md)")
        _check_workers(workers)
        result = run_closed_loop(case, workers=workers, qft_path=qft)
    except UserError as error:
        _fail(error)
    path = out or case.output_dir() / "closed_loop.h5"
    write_closed_loop(path, result, case.spec.to_yaml())
    typer.echo(f"wrote {path}")
    if plot:
        from hydrosize.plots import plot_closed_loop
        figure = plot_closed_loop(result, Path(path).with_suffix(".png"),
                                  title=f"{case.name}: configuration {case.spec.circuit.configuration}")
        typer.echo(f"wrote {figure}")
    typer.echo(f"{'load':>6} {'ref m/s':>8} {'status':>8} {'rise s':>7} {'settle s':>8} {'OS %':>7} "
               f"{'ss err':>9} {'sat s':>6} {'envelope':>8}")
    for row in result.table():
        def show(key, fmt):
            value = row.get(key, float("nan"))
            return format(value, fmt) if isinstance(value, float) else str(value)
        typer.echo(f"{row['load_kg']:6g} {row['reference_m_s']:+8.3f} {row['status']:>8} {show('rise_time_s', '7.3f')} "
                   f"{show('settling_time_s', '8.3f')} {show('overshoot_pct', '7.1f')} "
                   f"{show('steady_state_error_m_s', '9.2e')} {show('saturation_time_s', '6.2f')} "
                   f"{str(row.get('inside_envelope', '-')):>8}")
    failed = [r for r in result.runs if r.status != "ok"]
    for run in failed:
        typer.echo(f"{run.name}: {run.message}", err=True)
    if failed:
        typer.echo(f"{len(failed)} of {len(result.runs)} runs diverged", err=True)
        raise typer.Exit(code=1)


@app.command()
def pipeline(
    spec: Path = typer.Argument(..., help="Case spec (YAML) with the sections of the stages to run."),
    stages: Optional[str] = typer.Option(None, "--stages", help="Comma-separated subset, e.g. optimize,closed-loop."),
    force: bool = typer.Option(False, "--force", help="Rerun every stage, even those up to date."),
    plot: bool = typer.Option(False, "--plot", help="Write each stage's figures beside its artefact."),
):
    """Run the chain optimize -> identify -> qft-design -> closed-loop on one
    case into runs/<case>/, skipping every stage whose spec sections and
    input artefacts are unchanged; each stage takes the previous one's artefact."""
    from hydrosize.pipeline import ORDER, run_pipeline
    from hydrosize.specs import load_case

    try:
        case = load_case(spec)
        chosen = None
        if stages:
            chosen = [s.strip() for s in stages.split(",") if s.strip()]
            unknown = [s for s in chosen if s not in ORDER]
            if unknown:
                raise UserError(f"--stages: unknown stage {unknown[0]!r}; stages: {', '.join(ORDER)}")
        result = run_pipeline(case, chosen, force, plot=plot,
                              report=lambda o: typer.echo(f"{o.stage:12s} {o.action:8s} {o.artefact}  {o.detail}"))
    except UserError as error:
        _fail(error)
    except KeyboardInterrupt:
        typer.echo("interrupted; the stages that finished are kept", err=True)
        raise typer.Exit(code=130)
    typer.echo(f"{case.name}: {len(result.ran)} stage(s) ran, {len(result.outcomes) - len(result.ran)} up to date")


@app.command("qft-design")
def qft_design(
    spec: Path = typer.Argument(..., help="Case spec (YAML) with a qft section."),
    out: Optional[Path] = typer.Option(None, "--out", help="Artefact path; default runs/<spec stem>/qft.h5."),
    plot: bool = typer.Option(False, "--plot", help="Also write the QFT figures (PNG) beside the artefact."),
):
    """Design or analyse a QFT controller and prefilter for a plant family; write a qft_design artefact."""
    from hydrosize.qft.artefact import write_qft
    from hydrosize.qft.design import run_qft
    from hydrosize.specs import load_case

    try:
        case = load_case(spec)
        if case.spec.qft is None:
            raise UserError(f"{spec}: no qft section (see docs/qft.md)")
        result = run_qft(case.spec.qft, case.base_dir)
    except UserError as error:
        _fail(error)
    path = out or case.output_dir() / "qft.h5"
    write_qft(path, result, case.spec.to_yaml())
    typer.echo(f"wrote {path}")
    if plot:
        from hydrosize.qft.plots import plot_qft
        for figure in plot_qft(result, Path(path).parent, stem=Path(path).stem):
            typer.echo(f"wrote {figure}")
    typer.echo(f"C(s) = {result.controller.describe()}")
    typer.echo(f"F(s) = {result.prefilter.describe()}")
    typer.echo(result.analysis.table())
    margins = ", ".join(f"{name} {min(values):.3g} dB" for name, values in result.bound_margins_db.items())
    typer.echo(f"nominal loop's smallest margin from each bound at the design frequencies: {margins}")
    m = result.analysis.metrics
    typer.echo(f"high-frequency gain {m.hf_gain_db:.1f} dB (relative degree {m.relative_degree}); "
               f"nominal crossover {m.crossover_rad_s:.4g} rad/s; PM {m.phase_margin_deg:.1f} deg")
    if result.sampled is not None:
        broken = ", ".join(result.sampled.broken) or "nothing"
        typer.echo(f"sampled at {result.controller_discrete.sample_time_s:g} s "
                   f"({result.controller_discrete.method}): all specs met: {result.sampled.all_specs_met}; "
                   f"sampling breaks: {broken}")
    typer.echo(f"all specs met: {result.analysis.all_specs_met} ({result.wall_time_s:.3g} s)")


@app.command()
def report(spec: Path = typer.Argument(..., help="Case spec (YAML) whose artefacts to report on.")):
    """Write runs/<case>/report.md: every stage's key numbers and figures."""
    from hydrosize.report import write_report
    from hydrosize.specs import load_case

    try:
        case = load_case(spec)
        path = write_report(case.output_dir(), case.name)
    except UserError as error:
        _fail(error)
    typer.echo(f"wrote {path}")


@app.command()
def validate(spec: Path = typer.Argument(..., help="Case spec (YAML).")):
    """Check a spec and print it resolved, with every default filled in."""
    from hydrosize.specs import load_case

    try:
        case = load_case(spec)
    except UserError as error:
        _fail(error)
    import yaml

    data = case.spec.model_dump(mode="json")
    # The solver's defaults depend on the configuration: show the ones in force.
    data["solver"].update(method=case.spec.method, step_s=case.spec.step_s, rtol=case.spec.rtol)
    typer.echo(f"# {spec}: valid; resolved with every default")
    typer.echo(yaml.safe_dump(data, sort_keys=False), nl=False)


@app.command()
def schema():
    """Print the JSON schema of the case spec (for editors' YAML completion)."""
    from hydrosize.specs import case_json_schema

    json.dump(case_json_schema(), sys.stdout, indent=2)
    typer.echo()
