"""hydrosize's optimisers beside scipy's differential evolution and dual
annealing on standard bounded test functions with known global minima (issue
16): how many of ten seeds solve each, at 2 000 and at 10 000 evaluations.

Every box is shifted or skewed so no optimum sits at its centre (MNM's first
vertex). "Solved": the best value within 1e-4 max(1, |f*|) of the known
minimum. Every method gets the same budget: hydrosize's methods through
``max_evals``; differential evolution (polish on, L-BFGS-B) and dual annealing
through a counter that stops them at the budget. All run in this process.

Run: .venv/bin/python benchmarks/bench_global.py [--seeds N] [--budgets 2000 10000] [--methods ...]
Results go in docs/optimize.md ("Test functions").
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from hydrosize.optimize import minimize  # noqa: E402
from test_optimize_algorithms import hartmann3, hartmann6, rastrigin, shekel10, styblinski_tang  # noqa: E402


def ackley(x):
    n = x.size
    return float(-20 * np.exp(-0.2 * np.sqrt(np.sum(x ** 2) / n)) - np.exp(np.sum(np.cos(2 * np.pi * x)) / n)
                 + 20 + np.e)


def levy(x):
    w = 1 + (x - 1) / 4
    return float(np.sin(np.pi * w[0]) ** 2 + np.sum((w[:-1] - 1) ** 2 * (1 + 10 * np.sin(np.pi * w[:-1] + 1) ** 2))
                 + (w[-1] - 1) ** 2 * (1 + np.sin(2 * np.pi * w[-1]) ** 2))


def michalewicz(x):
    i = np.arange(1, x.size + 1)
    return -float(np.sum(np.sin(x) * np.sin(i * x ** 2 / np.pi) ** 20))


# name: (function, box, known minimum)
FUNCTIONS = {
    "Rastrigin 4-D": (rastrigin, [(-4.0, 5.12)] * 4, 0.0),
    "Ackley 5-D": (ackley, [(-20.0, 32.768)] * 5, 0.0),
    "Levy 5-D": (levy, [(-10.0, 10.0)] * 5, 0.0),
    "Styblinski-Tang 4-D": (styblinski_tang, [(-5.0, 5.0)] * 4, -39.16616570377142 * 4),
    "Hartmann-3": (hartmann3, [(0.0, 1.0)] * 3, -3.86278214782076),
    "Hartmann-6": (hartmann6, [(0.0, 1.0)] * 6, -3.32236801141551),
    "Shekel-10": (shekel10, [(0.0, 9.5)] * 4, -10.5362837262196),
    "Michalewicz 5-D": (michalewicz, [(0.0, np.pi)] * 5, -4.687658179),
}
METHODS = ("mnm", "cmaes", "pso", "differential_evolution", "dual_annealing")


class Budget(Exception):
    pass


class Counted:
    """The objective, stopping a scipy method at the budget with the best value seen."""

    def __init__(self, fun, budget):
        self.fun, self.budget, self.calls, self.best = fun, budget, 0, np.inf

    def __call__(self, x):
        if self.calls >= self.budget:
            raise Budget
        self.calls += 1
        value = self.fun(np.asarray(x, dtype=float))
        self.best = min(self.best, value)
        return value


def run(method, fun, box, seed, budget) -> float:
    if method in ("mnm", "cmaes", "pso"):
        return minimize(fun, box, method=method, seed=seed, max_evals=budget).fun
    from scipy import optimize

    counted = Counted(fun, budget)
    try:
        if method == "differential_evolution":
            optimize.differential_evolution(counted, box, seed=seed, maxiter=10**6, tol=0, polish=True)
        else:
            optimize.dual_annealing(counted, box, seed=seed, maxfun=budget)
    except Budget:
        pass
    return counted.best


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--budgets", type=int, nargs="+", default=[2000, 10000])
    parser.add_argument("--methods", nargs="+", default=list(METHODS))
    args = parser.parse_args()
    print("| function | budget | " + " | ".join(args.methods) + " |")
    print("|---|---|" + "---|" * len(args.methods))
    totals = {m: 0.0 for m in args.methods}
    for name, (fun, box, f_star) in FUNCTIONS.items():
        for budget in args.budgets:
            cells = []
            for method in args.methods:
                started = time.perf_counter()
                values = [run(method, fun, box, seed, budget) for seed in range(args.seeds)]
                totals[method] += time.perf_counter() - started
                solved = sum(v - f_star <= 1e-4 * max(1.0, abs(f_star)) for v in values)
                cells.append(f"{solved}/{args.seeds}")
            print(f"| {name} | {budget} | " + " | ".join(cells) + " |", flush=True)
    print("\nwall time per method: " + ", ".join(f"{m} {t:.0f} s" for m, t in totals.items()))


if __name__ == "__main__":
    main()
