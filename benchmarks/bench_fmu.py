"""The FMU inside fmpy: wall time per simulated second, against ``simulate``'s kernel in the same process.

    python benchmarks/bench_fmu.py [--repeat 5] [CASE ...]

For each shipped case (default both high-load cases), the FMU ``export-fmu`` writes is simulated
by fmpy on the case's command (fed as an input table with its rate) at communication steps of 1
and 10 ms, and the case by ``simulate``; best of ``--repeat`` runs each, alternating. Also the
FMU's own co-simulation in process (:class:`hydrosize.fmu.CoSimulation`, what ``doStep`` runs,
without fmpy and the FMI wrapper), to show where the time goes.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

from hydrosize import load_case
from hydrosize.fmu import CoSimulation, export_fmu
from hydrosize.simulation import command_grid, simulate

ROOT = Path(__file__).resolve().parents[1]


def _table(u, step_s, every):
    knots = u[::every]
    signals = np.zeros(knots.size, dtype=[("time", float), ("u", float), ("u_rate", float), ("F_ext", float)])
    signals["time"] = np.arange(knots.size) * every * step_s
    signals["u"] = knots
    signals["u_rate"][:-1] = np.diff(knots) / (every * step_s)
    return signals


def _in_process(spec, u, n_steps, every):
    run = CoSimulation(spec)
    h = spec.step_s * every
    run.start(float(u[0]))
    for k in range(n_steps // every):
        a, b = u[k * every], u[(k + 1) * every]
        run.advance(k * h, h, float(a), float((b - a) / h))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="*", default=["pocv_high_load", "cbv_high_load"])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print("| case | run | communication step | wall per simulated second (ms) | x real time | vs simulate |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for name in args.cases:
            case = load_case(ROOT / "configs" / f"{name}.yaml")
            spec = case.spec
            path = export_fmu(case).write(Path(folder) / f"{name}.fmu")
            u, n_steps = command_grid(spec.signal, spec.step_s)
            duration = n_steps * spec.step_s
            runs = {"simulate": lambda: simulate(case)}
            for every in (1, 10):
                table = _table(u, spec.step_s, every)
                runs[f"fmpy, {every} ms"] = (lambda t=table, e=every: simulate_fmu(
                    str(path), stop_time=duration, output_interval=e * spec.step_s, input=t,
                    output=["x", "v", "p_A", "p_B"]))
                runs[f"in process, {every} ms"] = lambda e=every: _in_process(spec, u, n_steps, e)
            for run in runs.values():      # warm: numba's caches, the FMU's extraction
                run()
            best = {label: float("inf") for label in runs}
            for _ in range(args.repeat):
                for label, run in runs.items():
                    started = time.perf_counter()
                    run()
                    best[label] = min(best[label], time.perf_counter() - started)
            for label, wall in best.items():
                kind, _, step = label.partition(", ")
                print(f"| {name} | {kind} | {step or '-'} | {wall / duration * 1e3:.3g} | {duration / wall:.0f} | "
                      f"{wall / best['simulate']:.1f}x |")


if __name__ == "__main__":
    main()
