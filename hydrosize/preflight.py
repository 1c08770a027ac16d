"""Checks a run passes before any work: where its artefacts go, and the memory it needs.

Without them a stage fails only at its end (an output path it cannot write, after a
whole optimisation) or dies in a ``MemoryError`` part-way; with them it is refused at
its start with one message naming the option or the fields, and nothing is written.

>>> run_memory_bytes(duration_s=10.0, step_s=1e-3, sample_rate_hz=1000.0, values_per_sample=44)
4000400
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from hydrosize.circuits import layout as L
from hydrosize.entries import attribute
from hydrosize.errors import UserError
from hydrosize.sim import signals

__all__ = ["BYTES_PER_VALUE", "FALLBACK_MEMORY_BYTES", "HDF5_SIGNATURE", "MEMORY_SHARE", "VALUES_PER_STEP", "check_memory",
           "check_output_path", "chirp_runs", "loop_runs", "memory_limit_bytes", "planned_runs",
           "PlannedRun", "record_runs", "run_memory_bytes", "signal_runs"]

BYTES_PER_VALUE = 8
# Per integration step: the time grid (built as integers, then scaled), the command
# sampled on it, its cached copy, and the temporaries of sampling it.
VALUES_PER_STEP = 6
# A run may take this share of the machine's memory: the rest is for the operating
# system, the other workers and the estimate's slack (it counts only the large arrays).
MEMORY_SHARE = 0.5
# Where the machine does not say how much memory it has.
FALLBACK_MEMORY_BYTES = 16 * 2 ** 30
_CGROUP_LIMITS = ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes")


def run_memory_bytes(duration_s: float, step_s: float, sample_rate_hz: float, values_per_sample: int,
                     values_per_step: int = VALUES_PER_STEP) -> int:
    """Estimated memory of one run's large arrays, bytes.

    Parameters
    ----------
    duration_s : float
        Simulated time, s.
    step_s : float
        Integration step, s.
    sample_rate_hz : float
        Rate the run stores its series at, Hz.
    values_per_sample : int
        Float64 values held per stored sample (states, auxiliary outputs, the command
        and the result's series made from them).
    values_per_step : int
        Float64 values held per integration step (the command grid); 0 for a run
        that builds no grid at the step (the closed loop).

    Returns
    -------
    int
        ``8 x (steps x values_per_step + samples x values_per_sample)``, with
        ``steps = duration / step + 1`` and ``samples = duration x rate + 1``
        (rounded, as the simulation rounds them).
    """
    steps, samples = _steps(duration_s, step_s), _samples(duration_s, sample_rate_hz)
    return BYTES_PER_VALUE * ((steps + 1) * values_per_step + samples * values_per_sample)


def _steps(duration_s: float, step_s: float) -> int:
    return max(1, round(duration_s / step_s))


def _samples(duration_s: float, sample_rate_hz: float) -> int:
    return round(duration_s * sample_rate_hz) + 1


def memory_limit_bytes() -> int:
    """The memory one run may take: :data:`MEMORY_SHARE` of the machine's physical memory
    (or of its container's limit, where that is lower), bytes."""
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        total = FALLBACK_MEMORY_BYTES
    for limit_file in _CGROUP_LIMITS:
        try:
            text = Path(limit_file).read_text().strip()
        except OSError:
            continue
        if text.isdigit():
            total = min(total, int(text))
    return int(MEMORY_SHARE * total)


@dataclass(frozen=True)
class PlannedRun:
    """One simulation a stage will make, as the fields of the spec that size it.

    Attributes
    ----------
    duration_s, step_s, sample_rate_hz : float
        Its simulated time (s), integration step (s) and storage rate (Hz).
    duration_field, step_field, rate_field : str
        The spec fields that set them, for a message.
    values_per_sample, values_per_step : int
        As :func:`run_memory_bytes` takes them.
    """

    duration_s: float
    duration_field: str
    step_s: float
    step_field: str
    sample_rate_hz: float
    rate_field: str
    values_per_sample: int
    values_per_step: int = VALUES_PER_STEP

    def memory_bytes(self) -> int:
        """The run's :func:`run_memory_bytes`."""
        return run_memory_bytes(self.duration_s, self.step_s, self.sample_rate_hz, self.values_per_sample,
                                self.values_per_step)

    def describe(self) -> str:
        """The fields that size the run and their values, for a message."""
        steps, samples = _steps(self.duration_s, self.step_s), _samples(self.duration_s, self.sample_rate_hz)
        grid = f"{steps:.3g} steps of {self.step_field} = {self.step_s:g} s, " if self.values_per_step else ""
        return (f"{grid}{self.duration_field} = {self.duration_s:g} s, {samples:.3g} samples at "
                f"{self.rate_field} = {self.sample_rate_hz:g} Hz")


def _stored_values(spec, extra: int = 0) -> int:
    # The recorded states, auxiliary outputs and command, then as many again in the result.
    from hydrosize.circuits.parameters import state_count   # numba's: only when a run is sized
    return 2 * (state_count(spec.circuit) + L.N_AUX + 1 + extra)


def _signal_duration_field(signal) -> str:
    if signal.kind == "csv":
        return "signal.path (its last t)"
    if signal.kind == "multistep":
        return "signal (its levels, hold_s and ramp_s)"
    return "signal.duration_s"


def planned_runs(case, stage) -> list:
    """The simulations a stage makes on a case, one :class:`PlannedRun` per distinct size.

    Parameters
    ----------
    case : LoadedCase
        The case (its folder locates a CSV command).
    stage : Stage
        The stage's registry entry: its ``preflight`` names the function that plans its
        runs (:func:`signal_runs`, :func:`chirp_runs`, :func:`record_runs`,
        :func:`loop_runs`); a stage without one (the QFT design) makes none sized by the spec.

    Returns
    -------
    list of PlannedRun

    Raises
    ------
    SpecError
        A CSV command cannot be read (the message names it).
    """
    if case.spec.circuit is None or stage.preflight is None:  # nothing simulates (the stage says so)
        return []
    return attribute(stage.preflight)(case)


def _solver(spec) -> tuple:
    return ("solver.step_s", spec.solver.output_rate_hz, "solver.output_rate_hz")


def signal_runs(case) -> list:
    """One run of the case's command (``simulate``, and every candidate of ``optimize``).

    Parameters
    ----------
    case : LoadedCase
        The case, with a circuit (its folder locates a CSV command).
    """
    spec = case.spec
    solver = _solver(spec)
    duration = signals.duration_s(spec.signal, case.base_dir)
    return [PlannedRun(duration, _signal_duration_field(spec.signal), spec.step_s, solver[0], solver[1],
                       solver[2], _stored_values(spec))]


def chirp_runs(case) -> list:
    """One chirp experiment on the model (``identify``; none for measured records).

    Parameters
    ----------
    case : LoadedCase
        The case, with a circuit; none planned without an ``identify`` section.
    """
    spec = case.spec
    if spec.identify is None or spec.identify.measured is not None:
        return []
    solver = _solver(spec)
    return [PlannedRun(spec.identify.chirp.duration_s, "identify.chirp.duration_s", spec.step_s, solver[0],
                       solver[1], solver[2], _stored_values(spec))]


def record_runs(case) -> list:
    """One simulation per record, over its span, stored at its own rate (``calibrate``; the time
    column only is read).

    Parameters
    ----------
    case : LoadedCase
        The case, with a circuit (its folder locates the records); none planned without a
        ``calibrate`` section.
    """
    from hydrosize.records import read_columns

    spec = case.spec
    if spec.calibrate is None:
        return []
    solver = _solver(spec)
    planned = []
    for k, item in enumerate(spec.calibrate.records):
        path, data = read_columns(item.path, [item.time_column], item.hdf5_group, case.base_dir,
                                  missing_hint=item.missing_hint)
        t = data[item.time_column]
        span = float(t[-1] - t[0]) if t.size > 1 else 0.0
        rate = (t.size - 1) / span if span > 0 else 1.0
        planned.append(PlannedRun(span, f"calibrate.records[{k}] ({path.name}: its time column)", spec.step_s,
                                  solver[0], rate, f"calibrate.records[{k}]'s sampling", _stored_values(spec)))
    return planned


def loop_runs(case) -> list:
    """One closed-loop run (``closed-loop``, ``verify``): it records the reference, its filtered copy,
    the error, the command and saturation too.

    Parameters
    ----------
    case : LoadedCase
        The case, with a circuit; none planned without a ``closed_loop`` section.
    """
    spec = case.spec
    if spec.closed_loop is None:
        return []
    section = spec.closed_loop
    return [PlannedRun(section.duration_s, "closed_loop.duration_s", spec.step_s, "solver.step_s",
                       section.sample_rate_hz, "closed_loop.sample_rate_hz", _stored_values(spec, 5), 0)]


def check_memory(case, stage, limit_bytes: int | None = None):
    """Refuse a stage whose runs would not fit in memory, before it starts.

    Parameters
    ----------
    case : LoadedCase
        The case.
    stage : Stage
        The registry entry of the stage about to run.
    limit_bytes : int, optional
        The memory a run may take; default :func:`memory_limit_bytes`.

    Raises
    ------
    UserError
        A run's estimate exceeds the limit; the message names the spec, the fields
        that size the run, the memory it would need and the memory allowed.
    """
    limit = memory_limit_bytes() if limit_bytes is None else limit_bytes
    for run in planned_runs(case, stage):
        need = run.memory_bytes()
        if need > limit:
            where = case.path or case.name
            step = f"lengthen {run.step_field}, " if run.values_per_step else ""
            raise UserError(
                f"{where}: {stage.name} would need about {need / 1e9:.3g} GB of memory per run ({run.describe()}); "
                f"a run may take {limit / 1e9:.3g} GB here ({MEMORY_SHARE:.0%} of the machine's memory): "
                f"{step}shorten the run or lower {run.rate_field}")


def check_output_path(path, option: str, folder: bool = False):
    """Refuse, before any work, an artefact path (or with ``folder``, an output folder)
    that cannot be written: a folder where the artefact file should go, a file that is
    no artefact where it should go (a spec, a CSV: never overwritten), a file where a
    folder is needed on the way, or a folder the user may not write into.

    Nothing is left behind: the write test makes a file in the nearest existing folder
    and removes it, and no folder is created.

    Parameters
    ----------
    path : path-like
        The artefact's path (or the folder).
    option : str
        Where the path came from (``--out``, ``output.directory``), for the message.
    folder : bool
        ``path`` is a folder the artefacts go into (it may exist).

    Raises
    ------
    UserError
        Naming the option, the path and what is wrong.
    """
    path = Path(path)
    where = f"{option} {str(path) if len(str(path)) <= 200 else str(path)[:100] + '...'}"
    try:
        _check_name_lengths(path, Path(path.anchor or "."), where)   # os.stat refuses them before anything else
        if path.is_dir() and not folder:
            raise UserError(f"{where}: is a folder; give the artefact's file path (e.g. {path / 'name.h5'})")
        if path.exists() and not path.is_dir() and folder:
            raise UserError(f"{where}: is a file; give a folder for the artefacts")
        if path.is_file() and not folder and not (_is_hdf5(path) or _holds_hdf5(path)):
            raise UserError(f"{where}: is a file that is no artefact (not HDF5), nor an FMU export-fmu wrote, and an "
                            f"artefact would replace it; give another path (e.g. {path.with_suffix('.h5')})")
        nearest = path if path.is_dir() else path.parent
        while not nearest.exists() and not nearest.is_symlink() and nearest.parent != nearest:
            nearest = nearest.parent
    except ValueError:  # a NUL in the path (os.stat refuses it)
        raise UserError(f"{where}: a path holds no NUL character") from None
    except OSError as error:  # ENAMETOOLONG for the whole path (PATH_MAX), ELOOP, EACCES on the way
        raise UserError(f"{where}: {error.strerror.lower()}") from None
    if not nearest.is_dir():
        raise UserError(f"{where}: {nearest} is {'a broken link' if nearest.is_symlink() else 'a file'}, "
                        "not a folder")
    _check_name_lengths(path, nearest, where)
    _check_writable(nearest, where)


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _holds_hdf5(path: Path) -> bool:
    """The file is a zip archive with an HDF5 member (an FMU ``export-fmu`` wrote holds its artefact)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as archive:
            return any(name.endswith(".h5") and archive.read(name)[:len(HDF5_SIGNATURE)] == HDF5_SIGNATURE
                       for name in archive.namelist())
    except (zipfile.BadZipFile, OSError, KeyError):
        return False


def _is_hdf5(path: Path) -> bool:
    """The file starts with HDF5's signature, at 0 or after a user block (512, 1024, 2048 ... bytes)."""
    try:
        with open(path, "rb") as handle:
            offset = 0
            while True:
                handle.seek(offset)
                head = handle.read(len(HDF5_SIGNATURE))
                if head == HDF5_SIGNATURE:
                    return True
                if len(head) < len(HDF5_SIGNATURE) or offset > 1 << 24:
                    return False
                offset = 512 if offset == 0 else offset * 2
    except OSError:
        return True   # unreadable: the write test says what is wrong


def _check_name_lengths(path: Path, nearest: Path, where: str):
    # The folders and the file still to be made: a long case name fails only when written.
    try:
        name_max = os.pathconf(nearest, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    for part in path.parts[len(nearest.parts):]:
        if len(os.fsencode(part)) > name_max:
            raise UserError(f"{where}: the name {part[:40]!r}... is longer than this file system's "
                            f"{name_max} bytes")


def _check_writable(folder: Path, where: str):
    # Trying is the one sure test: permission bits say nothing of a read-only file
    # system, and everything is writable to root by its bits.
    try:
        handle, probe = tempfile.mkstemp(prefix=".hydrosize-write-test-", dir=folder)
    except OSError as error:
        raise UserError(f"{where}: cannot write into {folder} ({error.strerror or error})") from None
    os.close(handle)
    os.unlink(probe)
