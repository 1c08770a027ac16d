"""The thesis's chapter 5 searches on our model: configuration 1 at 245 kg
with 2 (pilot ratios), 4 (pilot ratios and cracking pressures) and 10
parameters, and configuration 2's 4-parameter search, all by MNM with 15
restarts on the multistep polynomial. Prints a Markdown table for
docs/optimize.md.

Run: .venv/bin/python benchmarks/thesis_trends.py [--config2-budget N] [--skip-10]
"""
import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosize.optimize import size_valves  # noqa: E402
from hydrosize.specs import load_case  # noqa: E402

THESIS = {"pocv 2": 144.53, "pocv 4": 113.3, "pocv 10": 88.86, "cbv 4": 100.1}


def search(config, parameters, budget=None):
    case = load_case(ROOT / "configs" / config)
    case.spec.optimize.parameters = parameters
    case.spec.optimize.max_evals = budget
    case.spec.optimize.mnm.restarts = "thesis"  # the thesis's 15 restarts, as its searches ran
    started = time.perf_counter()
    sized = size_valves(case, workers=2)
    return sized, time.perf_counter() - started


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--config2-budget", type=int, default=1500)
    parser.add_argument("--skip-10", action="store_true")
    args = parser.parse_args()
    runs = {
        "pocv 2": ("pocv_high_load.yaml", {"pocv_a.pilot_ratio": None, "pocv_b.pilot_ratio": None}, None),
        "pocv 4": ("pocv_high_load.yaml", {"pocv_a.pilot_ratio": None, "pocv_b.pilot_ratio": None,
                                           "pocv_a.cracking_pressure_pa": None, "pocv_b.cracking_pressure_pa": None},
                   None),
        "pocv 10": ("pocv_high_load.yaml", None, None),
        "cbv 4": ("cbv_high_load.yaml", None, args.config2_budget),
    }
    if args.skip_10:
        runs.pop("pocv 10")
    rows = {}
    for label, (config, parameters, budget) in runs.items():
        sized, wall = search(config, parameters, budget)
        r = sized.result
        # The design written: the search's best, or the baseline where the search found nothing better.
        rows[label] = {"baseline": sized.baseline_objective, "best": sized.best_objective,
                       "search_best": r.fun, "kept_baseline": sized.kept_baseline, "ratio": sized.improvement_ratio,
                       "nfev": r.nfev, "wall_s": wall, "message": r.message, "x": sized.best_parameters}
        print(f"{label}: {sized.baseline_objective:.4g} -> {sized.best_objective:.4g} ({sized.improvement_ratio:.3f}"
              f"{'; baseline kept, the search reached ' + format(r.fun, '.4g') if sized.kept_baseline else ''}), "
              f"{r.nfev} evaluations, {wall:.0f} s; {r.message}", flush=True)
    print("\n| search | baseline (m/s³) | ours (m/s³) | ratio | evaluations | wall (s) | thesis (m/s³) |")
    print("|---|---|---|---|---|---|---|")
    for label, row in rows.items():
        print(f"| {label} | {row['baseline']:.4g} | {row['best']:.4g} | {row['ratio']:.3f} | {row['nfev']} | "
              f"{row['wall_s']:.0f} | {THESIS[label]} |")
    (ROOT / "runs").mkdir(exist_ok=True)
    (ROOT / "runs" / "thesis_trends.json").write_text(json.dumps(rows, indent=2, default=float))


if __name__ == "__main__":
    main()
