"""The ``hydrosize`` command line: thin; it loads, validates, calls the library, writes."""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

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
def validate(spec: Path = typer.Argument(..., help="Case spec (YAML).")):
    """Check a spec and print it resolved, with every default filled in."""
    from hydrosize.specs import load_case

    try:
        case = load_case(spec)
    except UserError as error:
        _fail(error)
    typer.echo(f"# {spec}: valid; resolved with every default")
    typer.echo(case.spec.to_yaml(), nl=False)


@app.command()
def schema():
    """Print the JSON schema of the case spec (for editors' YAML completion)."""
    from hydrosize.specs import case_json_schema

    json.dump(case_json_schema(), sys.stdout, indent=2)
    typer.echo()
