"""Fault injection (issue 17), on the real command in a subprocess.

- ``optimize`` with two workers, its parent killed with SIGKILL (and, apart,
  both workers killed): within 5 s no process of the run is left.
- Ctrl-C (to the process group, as a terminal sends it) and SIGTERM (to the
  command alone, as ``kill`` sends it) at 20 seeded random moments of
  ``simulate``, ``optimize`` and ``pipeline`` runs of 2-4 s: never a traceback
  or a segfault; exit 0 (the run had finished: its artefact is whole) or 128 +
  the signal's number with one line on stderr; every artefact left reads back
  whole and no temporary is left; a complete artefact is the uninterrupted
  run's; an interrupted search resumes (``--resume``) to the uninterrupted
  search's answer.

The moments start 0.1 s after the process: for its first 15-30 ms the
interpreter itself is starting and no code of hydrosize has run yet.
"""
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from hydrosize.stages import STAGES

_SCRIPT = Path(sys.executable).parent / "hydrosize"
COMMAND = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "hydrosize"]

# Configuration 2 by RK4 at 10 us over 23 s: 2.3 million steps, about 0.8 s of the 2.3 s run in the kernel.
SIMULATE = """
circuit: {configuration: 2}
load: {attached_mass_kg: 245}
signal: {kind: multistep, levels: [0, 1, -1, 0], hold_s: 5.0, ramp_s: 1.0}
solver: {method: rk4, step_s: 1.0e-5}
"""
# A PSO search of about 1 s (1 200 short simulations) in the command's own process.
OPTIMIZE = """
circuit: {configuration: 1}
load: {attached_mass_kg: 245}
signal: {kind: step, amplitude_v: 2.0, start_s: 0.05, duration_s: 0.6}
optimize:
  parameters: {pocv_a.pilot_ratio: [1, 5], pocv_b.cracking_pressure_pa: [0.3e5, 7e5]}
  method: pso
  workers: WORKERS
  pso: {swarm_size: 12, max_iter: ITERATIONS, patience: 1000}
"""
# Every pipeline stage, small.
PIPELINE = """
name: tiny
circuit: {configuration: 1}
load: {attached_mass_kg: 245}
signal: {kind: step, amplitude_v: 2.0, start_s: 0.05, duration_s: 0.5}
output: {directory: OUT}
optimize: {parameters: {pocv_a.pilot_ratio: [1, 5]}, max_evals: 30, workers: 1}
identify:
  loads_kg: [0]
  amplitudes_v: [1.18]
  asymmetric: null
  chirp: {duration_s: 20, omega_min_rad_s: 1.0}
  workers: 1
qft:
  family_from: unused.h5
  controller: {mode: given, gain: 300, zeros_rad_s: [10], integrators: 1}
  prefilter: {mode: given, gain: 1}
closed_loop: {loads_kg: [0], references_m_s: [0.03], duration_s: 0.6, workers: 1}
"""

EARLIEST_S = 0.1
# How far past an uninterrupted run's length the moments reach (some land after it).
LATE_FRACTION = 1.1
# Another seed draws other moments: HYDROSIZE_FAULT_SEED=5 pytest tests/test_faults.py
SEED = int(os.environ.get("HYDROSIZE_FAULT_SEED", "17"))
COMMANDS = ["simulate"] * 7 + ["optimize"] * 7 + ["pipeline"] * 6


def _plan():
    rng = random.Random(SEED)
    commands = list(COMMANDS)
    rng.shuffle(commands)
    return [(command, rng.choice([signal.SIGINT, signal.SIGTERM]), rng.random()) for command in commands]


TRIALS = _plan()


def _start(args, cwd, env=None):
    return subprocess.Popen(COMMAND + [str(a) for a in args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env={**os.environ, **(env or {})})


def _run(args, cwd):
    started = time.perf_counter()
    process = _start(args, cwd)
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    return time.perf_counter() - started


def _group(pgid):
    """Live (not zombie) processes of the process group ``pgid``, from /proc."""
    alive = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # after the command name, which may hold spaces
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(entry))
    return alive


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """The specs, and each command's uninterrupted run: its artefact and its wall time."""
    folder = tmp_path_factory.mktemp("faults")
    (folder / "sim.yaml").write_text(SIMULATE)
    (folder / "opt.yaml").write_text(OPTIMIZE.replace("WORKERS", "1").replace("ITERATIONS", "100"))
    (folder / "opt2.yaml").write_text(OPTIMIZE.replace("WORKERS", "2").replace("ITERATIONS", "100000"))
    # A first pipeline compiles whatever kernel numba's cache lacks (every kernel the runs use), so
    # the walls measured next, which set the moments, are the runs' own.
    (folder / "warm.yaml").write_text(PIPELINE.replace("OUT", str(folder / "warm")))
    _run(["pipeline", "warm.yaml"], folder)
    walls = {
        "simulate": _run(["simulate", "sim.yaml", "--out", "whole/sim.h5", "--quiet"], folder),
        "optimize": _run(["optimize", "opt.yaml", "--out", "whole/optimize.h5", "--quiet"], folder),
    }
    (folder / "pipe.yaml").write_text(PIPELINE.replace("OUT", str(folder / "whole_pipeline")))
    walls["pipeline"] = _run(["pipeline", "pipe.yaml"], folder)
    return folder, walls


def _datasets(path):
    """Every dataset of an HDF5 file, read in full (a torn file fails here)."""
    values = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, item: values.update({name: item[()]}) if isinstance(item, h5py.Dataset) else None)
        return dict(f.attrs), values


def _search(path):
    with h5py.File(path, "r") as f:
        return (bool(f.attrs["incomplete"]), int(f.attrs["nfev"]), float(f.attrs["best_objective"]),
                f["parameters/best"][()], f["history/objective"][()])


def _same_search(path, whole):
    got, expected = _search(path), _search(whole)
    assert not got[0] and not expected[0]
    assert got[1:3] == expected[1:3], (got[1:3], expected[1:3])
    assert np.array_equal(got[3], expected[3]) and np.array_equal(got[4], expected[4])


def _check_artefacts(out_dir):
    """No temporary left; every artefact reads back whole, as its stage's result too."""
    by_file = {stage.artefact: stage for stage in STAGES}
    assert not [p.name for p in out_dir.rglob(".*.tmp")], "a temporary was left"
    for path in out_dir.rglob("*.h5"):
        attrs, _ = _datasets(path)
        assert attrs["kind"] == by_file[path.name].kind
        by_file[path.name].result_type().read(path)


@pytest.mark.parametrize("trial", range(len(TRIALS)),
                         ids=[f"{i:02d}-{c}-{signal.Signals(s).name}-{f:.2f}" for i, (c, s, f) in enumerate(TRIALS)])
def test_a_signal_at_any_moment_ends_cleanly(folder, trial):
    folder, walls = folder
    command, signum, fraction = TRIALS[trial]
    out_dir = folder / f"trial{trial:02d}"
    whole = folder / "whole"
    if command == "simulate":
        args, artefact = ["simulate", "sim.yaml", "--out", out_dir / "sim.h5", "--quiet"], out_dir / "sim.h5"
    elif command == "optimize":
        args, artefact = ["optimize", "opt.yaml", "--out", out_dir / "optimize.h5", "--quiet"], out_dir / "optimize.h5"
    else:
        (folder / f"pipe{trial:02d}.yaml").write_text(PIPELINE.replace("OUT", str(out_dir)))
        args, artefact = ["pipeline", f"pipe{trial:02d}.yaml"], None
    delay_s = EARLIEST_S + fraction * (LATE_FRACTION * walls[command] - EARLIEST_S)
    process = _start(args, folder)
    time.sleep(delay_s)
    if signum == signal.SIGINT:
        os.killpg(process.pid, signal.SIGINT)  # a terminal's Ctrl-C reaches the whole group
    else:
        process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=120)
    code = process.returncode
    described = f"{command} signalled {signal.Signals(signum).name} at {delay_s:.2f} s: exit {code}\n{err}"

    assert code not in (-signal.SIGSEGV, 128 + signal.SIGSEGV), "segfault: " + described
    assert "Traceback" not in err, described
    assert code in (0, 128 + signum), described
    lines = err.strip().splitlines()
    assert len(lines) == (1 if code else 0), described
    if out_dir.exists():
        _check_artefacts(out_dir)

    if command == "simulate":
        if code == 0 or artefact.exists():  # written only whole, and then the uninterrupted run's
            assert code or "RMS jerk" in out, described
            got, expected = _datasets(artefact)[1], _datasets(whole / "sim.h5")[1]
            assert got.keys() == expected.keys()
            assert all(np.array_equal(got[k], expected[k]) for k in got), described
        else:
            assert "nothing written" in err, described
    elif command == "optimize":
        if not artefact.exists():
            assert code and "nothing written" in err, described
        elif _search(artefact)[0]:  # saved as incomplete: it resumes to the uninterrupted answer
            assert code and "--resume" in err, described
            resumed = subprocess.run(COMMAND + ["optimize", "opt.yaml", "--out", str(artefact), "--resume", "--quiet"],
                                     cwd=folder, capture_output=True, text=True, timeout=120)
            assert resumed.returncode == 0, resumed.stderr
            _same_search(artefact, whole / "optimize.h5")
        else:
            _same_search(artefact, whole / "optimize.h5")
    else:
        if code == 0:
            assert "stage(s) ran" in out, described
        else:
            assert "the stages that finished are kept" in err or "the command had finished" in err, described


def _wait_for_workers(process, count, timeout_s=60):
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        workers = [pid for pid in _group(process.pid) if pid != process.pid]
        if len(workers) >= count:
            return workers
        time.sleep(0.1)
    pytest.fail("the pool did not start")


@pytest.mark.parametrize("victim", ["parent", "workers"])
def test_no_process_of_an_optimize_killed_outright_remains(folder, victim):
    folder, _ = folder
    process = _start(["optimize", "opt2.yaml", "--out", folder / f"killed-{victim}" / "optimize.h5", "--quiet"],
                     folder, env={"HYDROSIZE_MAX_WORKERS": "2"})
    try:
        workers = _wait_for_workers(process, 2)
        time.sleep(0.5)  # the workers busy
        for pid in ([process.pid] if victim == "parent" else workers):
            os.kill(pid, signal.SIGKILL)
        out, err = process.communicate(timeout=30)
        deadline = time.time() + 5.0
        while _group(process.pid) and time.time() < deadline:
            time.sleep(0.1)
        assert _group(process.pid) == [], "processes of the run outlived it by 5 s"
        if victim == "workers":  # the parent says so in one line, and writes nothing
            assert process.returncode == 2 and "Traceback" not in err, err
            assert err.strip().splitlines() == [err.strip()] and "worker process ended abruptly" in err
            assert not (folder / "killed-workers" / "optimize.h5").exists()
    finally:
        for pid in _group(process.pid):  # leave the machine clean even when the test fails
            os.kill(pid, signal.SIGKILL)
