"""Shared helpers: build specs in code, run them jitted or as plain Python."""
import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydrosize.simulation import simulate
from hydrosize.specs import CaseSpec

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
SHARED = ROOT.parent / "shared"
# The thesis's published numbers (shared/reference/thesis-tables.yaml), kept
# here so the suite runs from any checkout; a test checks the copy is current.
THESIS_TABLES = ROOT / "tests" / "data" / "thesis-tables.yaml"


def make_spec(configuration=1, mass_kg=245.0, signal=None, **sections) -> CaseSpec:
    """A case spec from plain dicts, thesis defaults elsewhere."""
    data = {"circuit": {"configuration": configuration, **sections.pop("circuit", {})},
            "load": {"attached_mass_kg": mass_kg, **sections.pop("load", {})},
            "signal": signal or {"kind": "step", "amplitude_v": 2.0, "start_s": 0.05, "duration_s": 1.0}}
    data.update(sections)
    return CaseSpec.model_validate(data)


_PLAIN_PYTHON_RUNNER = """
import json, sys
import numpy as np
from hydrosize.simulation import simulate
from hydrosize.specs import CaseSpec
spec = CaseSpec.model_validate(json.loads(sys.argv[1]))
r = simulate(spec)
np.savez(sys.argv[2], **r.series(), rms_jerk=r.rms_jerk)
"""


class _Series:
    def __init__(self, data):
        self.__dict__.update({k: data[k] for k in data.files})


def run(spec: CaseSpec, backend: str = "jit", tmp_path=None):
    """Simulate ``spec`` with the jitted kernels, or as plain Python
    (``NUMBA_DISABLE_JIT=1`` in a subprocess, since numba reads it at import)."""
    if backend == "jit":
        return simulate(spec)
    out = Path(tmp_path) / "plain.npz"
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    subprocess.run([sys.executable, "-c", _PLAIN_PYTHON_RUNNER, json.dumps(spec.model_dump(mode="json")),
                    str(out)], check=True, env=env, cwd=ROOT)
    return _Series(np.load(out))


@pytest.fixture(params=["jit", "python"])
def backend(request):
    """Both paths of the kernels: numba-compiled and plain Python."""
    return request.param


def sweep_locally_and_on_dask(base, axes, stage, out):
    """The same sweep on two local processes and on a two-worker Dask ``LocalCluster``
    (skipped without ``distributed``): ``(local, dask)`` results."""
    from hydrosize.executors import make_executor
    from hydrosize.sweep import run_sweep

    distributed = pytest.importorskip("distributed")
    local = run_sweep(base, axes, stage, out / "local", make_executor(2))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        executor = make_executor(scheduler=cluster)
        try:
            dask = run_sweep(base, axes, stage, out / "dask", executor)
        finally:
            executor.close()
    return local, dask


@contextlib.contextmanager
def recording_writes():
    """The artefacts and temporary files a run makes, while the block runs: every
    ``write_artefact`` path and every ``tempfile`` file or folder, in order (a chain in
    memory makes none but the artefacts asked for, and their atomic-write files beside them)."""
    import tempfile

    import hydrosize.artefacts.hdf5 as artefacts

    paths = []
    write, mkstemp, mkdtemp = artefacts.write_artefact, tempfile.mkstemp, tempfile.mkdtemp

    def write_artefact(path, *args, **kwargs):
        paths.append(Path(path))
        return write(path, *args, **kwargs)

    def recorded(make):
        def wrapper(*args, **kwargs):
            made = make(*args, **kwargs)
            paths.append(Path(made[1] if isinstance(made, tuple) else made))
            return made
        return wrapper

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(artefacts, "write_artefact", write_artefact)
        patch.setattr(tempfile, "mkstemp", recorded(mkstemp))
        patch.setattr(tempfile, "mkdtemp", recorded(mkdtemp))
        yield paths


@pytest.fixture
def written():
    """:func:`recording_writes` around the test."""
    with recording_writes() as paths:
        yield paths


# tests/data holds files the tests read, not tests (the toy stage package among them).
collect_ignore_glob = ["data/*"]
