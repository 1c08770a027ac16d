"""Optimisers side by side on the configuration 1 10-parameter valve-sizing
problem (configs/pocv_high_load.yaml: 245 kg, multistep polynomial), and
the wall time of the full 15-restart MNM on this machine.

Run: make bench-optimize   (needs the bench extra: pip install -e '.[bench]')
     .venv/bin/python benchmarks/bench_optimize.py [--budget N] [--skip-full]
Results go in docs/benchmarks.md.

Every method gets the same evaluation budget on one core (workers=1, so
wall times compare); "to 1 %" is the evaluations and wall time each needed
to come within 1 % of the best value any method found.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosize.optimize import ValveSizingProblem, minimize, size_valves  # noqa: E402
from hydrosize.specs import load_case  # noqa: E402


class Recorder:
    """The objective, recording (wall time, value) of every call."""

    def __init__(self, fun, lower, upper):
        self.fun, self.lower, self.upper = fun, lower, upper
        self.times, self.values = [], []
        self.started = time.perf_counter()

    def __call__(self, x):
        x = np.clip(np.asarray(x, float), self.lower, self.upper)  # CMA-ES samples outside
        value = self.fun(x)
        self.times.append(time.perf_counter() - self.started)
        self.values.append(value)
        return value


def run_methods(problem, budget, seed=0):
    from scipy.optimize import Bounds, differential_evolution, dual_annealing
    from scipy.optimize import minimize as scipy_minimize

    lower, upper = problem.lower, problem.upper
    # Scale to the unit box so every method sees a well-conditioned problem.
    unit = lambda z: problem(lower + np.clip(z, 0, 1) * (upper - lower))  # noqa: E731
    zeros, ones = np.zeros(lower.size), np.ones(lower.size)
    centre = 0.5 * ones
    runs = {}

    def record(name, call):
        recorder = Recorder(unit, zeros, ones)
        started = time.perf_counter()
        call(recorder)
        runs[name] = {"values": np.array(recorder.values[:budget]), "times": np.array(recorder.times[:budget]),
                      "wall_s": time.perf_counter() - started}
        print(f"{name}: best {np.min(recorder.values):.5g} after {len(recorder.values)} evaluations, "
              f"{runs[name]['wall_s']:.0f} s", flush=True)

    record("MNM", lambda f: minimize(f, list(zip(zeros, ones)), method="mnm", max_evals=budget,
                                     xatol=1e-3, fatol=0.05, adaptive=True))
    record("PSO", lambda f: minimize(f, list(zip(zeros, ones)), method="pso", seed=seed, max_evals=budget,
                                     patience=30))
    record("scipy differential_evolution",
           lambda f: differential_evolution(f, Bounds(zeros, ones), seed=seed, polish=False, popsize=10, tol=0,
                                            maxiter=budget // (10 * lower.size)))
    record("scipy dual_annealing",
           lambda f: dual_annealing(f, list(zip(zeros, ones)), maxfun=budget, seed=seed, x0=centre))
    record("scipy Nelder-Mead (bounded)",
           lambda f: scipy_minimize(f, centre, method="Nelder-Mead", bounds=list(zip(zeros, ones)),
                                    options={"maxfev": budget, "adaptive": True, "xatol": 1e-4, "fatol": 1e-3}))
    record("CMA-ES (hydrosize: BIPOP, 2x population)",
           lambda f: minimize(f, list(zip(zeros, ones)), method="cmaes", seed=seed, max_evals=budget))
    return runs


def to_within(runs, fraction=0.01):
    best = min(run["values"].min() for run in runs.values())
    threshold = best * (1 + fraction)
    table = {}
    for name, run in runs.items():
        hits = np.nonzero(run["values"] <= threshold)[0]
        table[name] = {"best": float(run["values"].min()), "evaluations": int(run["values"].size),
                       "to_1pct_evals": int(hits[0] + 1) if hits.size else None,
                       "to_1pct_wall_s": float(run["times"][hits[0]]) if hits.size else None,
                       "wall_s": run["wall_s"]}
    return best, table


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--budget", type=int, default=2000)
    parser.add_argument("--skip-full", action="store_true")
    parser.add_argument("--skip-compare", action="store_true")
    parser.add_argument("--methods", default=None, help="Comma-separated subset of the comparison's methods.")
    args = parser.parse_args()
    case = load_case(ROOT / "configs" / "pocv_high_load.yaml")
    problem = ValveSizingProblem(case.spec)
    started = time.perf_counter()
    baseline = problem(problem.baseline())
    per_eval = time.perf_counter() - started
    print(f"baseline RMS jerk {baseline:.5g} m/s^3; one evaluation {per_eval * 1e3:.0f} ms", flush=True)
    report = {"baseline": baseline}
    if not args.skip_full:
        sized = size_valves(case, workers=2)
        r = sized.result
        report["full_mnm"] = {"best": r.fun, "nfev": r.nfev, "ncalls": r.ncalls, "wall_s": r.wall_time_s,
                              "message": r.message, "x": sized.best_parameters}
        print(f"full 15-restart MNM, 2 workers: {baseline:.5g} -> {r.fun:.5g} m/s^3, {r.nfev} evaluations "
              f"({r.ncalls} computed) in {r.wall_time_s:.0f} s; {r.message}", flush=True)
    if not args.skip_compare:
        runs = run_methods(problem, args.budget)
        best, table = to_within(runs)
        report["compare"] = {"budget": args.budget, "best": best, "table": table}
        print(f"\n| method | best (m/s³) | evaluations to 1 % of {best:.4g} | wall to 1 % (s) | wall (s) |")
        print("|---|---|---|---|---|")
        for name, row in table.items():
            evals = row["to_1pct_evals"] if row["to_1pct_evals"] is not None else "not reached"
            wall = f"{row['to_1pct_wall_s']:.0f}" if row["to_1pct_wall_s"] is not None else "—"
            print(f"| {name} | {row['best']:.4g} | {evals} | {wall} | {row['wall_s']:.0f} |")
    Path(ROOT / "runs").mkdir(exist_ok=True)
    (ROOT / "runs" / "bench_optimize.json").write_text(json.dumps(report, indent=2, default=float))


if __name__ == "__main__":
    main()
