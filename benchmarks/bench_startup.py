"""Start-up: the wall time of short commands, warm (numba's caches and the OS's file
cache filled by a first run), against the bare interpreter started the same way.

    python benchmarks/bench_startup.py [--repeat 7] [--source DIR]

``--source`` runs another checkout's package (``PYTHONPATH=DIR``): the same
measurement on the commit before, in the same session. Prints the median and the
range of each command, its ratio to ``python -c pass``, and whether importing
``hydrosize.optimize`` loads numba.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _timed(command, env, cwd, repeat):
    subprocess.run(command, env=env, cwd=cwd, check=True, capture_output=True)  # warm: caches, files
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        subprocess.run(command, env=env, cwd=cwd, check=True, capture_output=True)
        times.append(time.perf_counter() - started)
    return times


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--source", type=Path, default=None, help="a checkout whose hydrosize to time")
    args = parser.parse_args()
    env = dict(os.environ)
    cwd = ROOT  # python puts the working folder first on the path: run in the checkout timed
    if args.source is not None:
        cwd = args.source.resolve()
        env["PYTHONPATH"] = str(cwd)
    out = Path(tempfile.mkdtemp(prefix="bench-startup-")) / "sim.h5"
    python = [sys.executable]
    commands = {
        "python -c pass": python + ["-c", "pass"],
        "import hydrosize.optimize": python + ["-c", "import hydrosize.optimize"],
        "hydrosize --help": python + ["-m", "hydrosize", "--help"],
        "hydrosize simulate configs/cbv_high_load.yaml": python + ["-m", "hydrosize", "simulate",
                                                                   "configs/cbv_high_load.yaml", "--out", str(out)],
    }
    probe = subprocess.run(python + ["-c", "import sys, hydrosize, hydrosize.optimize; "
                                     "print(hydrosize.__file__); print('numba' in sys.modules)"],
                           env=env, cwd=cwd, check=True, capture_output=True, text=True).stdout.split()
    print(f"package: {probe[0]}")
    print(f"import hydrosize.optimize loads numba: {probe[1]}")
    reference = None
    print(f"{'command':48s} {'median s':>9s} {'min-max s':>13s} {'x python':>9s}")
    for name, command in commands.items():
        times = _timed(command, env, cwd, args.repeat)
        median = statistics.median(times)
        reference = reference or median
        print(f"{name:48s} {median:9.3f} {min(times):6.3f}-{max(times):.3f} {median / reference:9.1f}")


if __name__ == "__main__":
    main()
