"""``export-fmu``: the case's circuit as an FMI 2.0 co-simulation FMU (:func:`export_fmu`).

The FMU is built by pythonfmu (a maintained packager of Python co-simulation
FMUs whose wrapper runs in any FMI 2.0 importer that can load a Python
interpreter): a three-line script subclassing :class:`~hydrosize.fmu.slave.ActuatorSlave`,
and the export's own artefact, the case inside it, as a resource. Before it is
written, the export checks the FMU's co-simulation against ``simulate``
(:class:`~hydrosize.fmu.result.FmuExport`).
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hydrosize.errors import UserError
from hydrosize.fmu.result import CHANNELS, FmuExport
from hydrosize.fmu.runtime import CoSimulation, interface, output_names, parameter_paths
from hydrosize.fmu.slave import BUNDLE, MODEL_NAME
from hydrosize.specs import LoadedCase, as_loaded_case

__all__ = ["SCRIPT", "build_archive", "check_cosimulation", "export_fmu"]

#: The FMU's script (``resources/hydrosize_actuator.py``): the installed hydrosize runs it.
SCRIPT = f'''"""hydrosize's actuator FMU: the case is resources/{BUNDLE.as_posix()} (hydrosize export-fmu)."""
from hydrosize.fmu.slave import ActuatorSlave, hold_namespace

hold_namespace(globals())   # pythonfmu's wrapper releases a reference to it (hydrosize.fmu.slave)


class {MODEL_NAME}(ActuatorSlave):
    """The circuit of the case this FMU was exported from."""
'''


def check_cosimulation(spec, base_dir=None) -> dict:
    """The FMU's co-simulation (:class:`CoSimulation`) a case's step at a time on the case's
    command, given at each step with its rate over the step, against ``simulate`` of the case.

    Parameters
    ----------
    spec : CaseSpec
        The case.
    base_dir : path-like, optional
        Folder of the case's relative paths.

    Returns
    -------
    dict
        ``FmuExport``'s ``t``, ``reference``, ``cosimulated``, ``relative_rms`` and the two wall times.
    """
    from hydrosize.simulation import command_grid, simulate

    reference = simulate(spec, base_dir=base_dir)
    u_grid, n_steps = command_grid(spec.signal, spec.step_s, base_dir)
    run = CoSimulation(spec)
    h = run.step_s
    every = spec.record_every
    rows = n_steps // every + 1
    cosimulated = {name: np.empty(rows) for name in CHANNELS}
    started = time.perf_counter()
    run.start(float(u_grid[0]))
    out = run.outputs()
    for name in CHANNELS:
        cosimulated[name][0] = out[name]
    for k in range(n_steps):
        run.advance(k * h, h, float(u_grid[k]), float((u_grid[k + 1] - u_grid[k]) / h))
        if (k + 1) % every == 0:
            out = run.outputs()
            for name in CHANNELS:
                cosimulated[name][(k + 1) // every] = out[name]
    wall = time.perf_counter() - started
    series = {name: np.asarray(getattr(reference, name)) for name in CHANNELS}
    relative = {name: float(np.sqrt(np.mean((cosimulated[name] - series[name]) ** 2))
                            / max(np.sqrt(np.mean(series[name] ** 2)), 1e-300)) for name in CHANNELS}
    return {"t": np.asarray(reference.t), "reference": series, "cosimulated": cosimulated, "relative_rms": relative,
            "cosimulation_wall_time_s": wall, "simulate_wall_time_s": reference.wall_time_s}


def build_archive(result) -> bytes:
    """The FMU of an export: pythonfmu's build of :data:`SCRIPT` with the export's artefact.

    Parameters
    ----------
    result : FmuExport
        The export (its :attr:`~FmuExport.archive` is not read).
    """
    from pythonfmu import FmuBuilder

    from hydrosize.artefacts import artefact_image

    saved_path, saved_modules = list(sys.path), set(sys.modules)
    with tempfile.TemporaryDirectory(prefix="hydrosize_fmu_") as folder:
        folder = Path(folder)
        bundle = folder / BUNDLE
        bundle.parent.mkdir()
        bundle.write_bytes(artefact_image(result.KIND, result._spec_yaml(), result._fill))
        script = folder / "hydrosize_actuator.py"
        script.write_text(SCRIPT, encoding="utf-8")
        try:
            built = FmuBuilder.build_FMU(script, dest=folder / "out", project_files=[bundle.parent],
                                         canGetAndSetFMUstate=True, canHandleVariableCommunicationStepSize=True)
            archive = Path(built).read_bytes()
        finally:
            # pythonfmu leaves its build folder on sys.path and the script imported.
            sys.path[:] = saved_path
            for name in set(sys.modules) - saved_modules:
                if name == "hydrosize_actuator":
                    del sys.modules[name]
    return archive


def export_fmu(case, *, workers=None, progress=None, inputs=None) -> FmuExport:
    """Export a case's circuit as an FMI 2.0 co-simulation FMU, checked against ``simulate``.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        The case: its circuit, load and initial state (the FMU's parameters, each settable),
        its solver (what ``doStep`` runs) and its command (the check's; an importer gives its own).
    workers, progress, inputs
        Accepted for the shape every stage shares: the export runs in this process.

    Returns
    -------
    FmuExport
        Its :meth:`~FmuExport.write` writes the FMU.

    Raises
    ------
    UserError
        A CSV command: an importer feeds a recorded command as the FMU's input ``u``.
    """
    base_dir = case.base_dir if isinstance(case, LoadedCase) else None
    loaded = as_loaded_case(case)
    loaded.section("circuit", "export-fmu", "docs/fmu.md")
    spec = loaded.spec
    if spec.signal.kind == "csv":
        raise UserError(f"signal.kind: csv is not exported (the file would not travel with the FMU); the importer "
                        f"feeds a recorded command as the FMU's input u: give the case a built-in command "
                        f"(step, multistep, ...) for the export's check")
    check = check_cosimulation(spec, base_dir)
    result = FmuExport(parameters=parameter_paths(spec), outputs=output_names(spec), interface=interface(spec),
                       spec=spec, **check)
    result.archive = build_archive(result)
    return result
