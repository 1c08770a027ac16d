"""Configuration 2's sizing over the CBVs' poppet dynamics (docs/model.md, "Configuration 2's RMS
jerk"): the shipped cases cbv_high_load and cbv_low_load by MNM at their default budget (15 local
runs), from the box's centroid or from the baseline, with both CBVs' main poppets static or second
order (no pilot lag: a lagged CBV pilot chatters), with or without hysteresis (a reseat pressure
below the opening one). Prints one Markdown row per setting: the
baseline's RMS jerk and retraction oscillations (more than 15: a limit cycle, which section 5.4.2's
finding excludes), the search's ratio, and which parameters end on the box's edge.

Run: .venv/bin/python benchmarks/cbv_sweep.py [--frequencies 50,100,200,300] [--damping 0.5,1,2]
     [--hysteresis 0,7e5] [--start centroid|baseline] [--cases cbv_high_load,cbv_low_load] [--workers 2]
(the whole default grid, both starts: about an hour on 2 cores)
"""
import argparse
import itertools
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosize.optimize import size_valves  # noqa: E402
from hydrosize.sim.metrics import oscillation_cycles  # noqa: E402
from hydrosize.simulation.run import simulate  # noqa: E402
from hydrosize.specs import load_case  # noqa: E402
from hydrosize.specs.params import with_values  # noqa: E402

EDGE_SHARE = 0.03  # within 3 % of the box's width from a bound: "on the edge", as docs/optimize.md


def run(task):
    case, frequency_hz, damping_ratio, hysteresis_pa, start = task
    spec = load_case(ROOT / "configs" / f"{case}.yaml").spec
    values = {"optimize.mnm.start": start}
    if frequency_hz is not None:
        dynamics = {"model": "second_order", "natural_frequency_hz": frequency_hz,
                    "damping_ratio": damping_ratio, "pilot_time_constant_s": 0.0, "hysteresis_pa": hysteresis_pa}
        values.update({"circuit.cbv_a.dynamics": dynamics, "circuit.cbv_b.dynamics": dynamics})
    spec = with_values(spec, values)
    started = time.perf_counter()
    baseline = simulate(spec)
    sized = size_valves(spec, workers=1)
    problem = sized.problem
    edges = [name for name, x, low, high in zip(problem.names, sized.best_x, problem.lower, problem.upper)
             if min(x - low, high - x) <= EDGE_SHARE * (high - low)]
    return {"case": case, "frequency_hz": frequency_hz, "damping_ratio": damping_ratio,
            "hysteresis_pa": hysteresis_pa, "start": start,
            "baseline": sized.baseline_objective, "best": sized.best_objective,
            "cycles": oscillation_cycles(baseline.t, baseline.v, baseline.u, -1),
            "best_parameters": sized.best_parameters, "edges": edges, "nfev": sized.result.nfev,
            "wall_s": time.perf_counter() - started}


def row(r) -> str:
    setting = "static" if r["frequency_hz"] is None else f"{r['frequency_hz']:g} Hz, zeta {r['damping_ratio']:g}"
    if r["hysteresis_pa"]:
        setting += f", hysteresis {r['hysteresis_pa'] / 1e6:g} MPa"
    x = ", ".join(f"{value:.2f}" for value in r["best_parameters"].values())
    return (f"| {r['case']} | {r['start']} | {setting} | {r['baseline']:.3g} ({r['cycles']}) | {r['best']:.3g} | "
            f"{r['best'] / r['baseline']:.3f} | {x} | {', '.join(r['edges']) or '-'} | {r['nfev']} |")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--cases", default="cbv_high_load,cbv_low_load")
    parser.add_argument("--frequencies", default="50,100,200,300")
    parser.add_argument("--damping", default="0.5,1,2")
    parser.add_argument("--hysteresis", default="0", help="hysteresis, Pa, comma-separated")
    parser.add_argument("--static", action=argparse.BooleanOptionalAction, default=True,
                        help="include the static valves' row")
    parser.add_argument("--start", choices=("centroid", "baseline"), default="centroid")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    settings = [(None, None, 0.0)] if args.static else []
    settings += list(itertools.product((float(f) for f in args.frequencies.split(",")),
                                       (float(z) for z in args.damping.split(",")),
                                       (float(h) for h in args.hysteresis.split(","))))
    tasks = [(case, f, z, h, args.start) for case in args.cases.split(",") for f, z, h in settings]
    print("| case | start | CBV poppets | baseline RMS jerk (retraction oscillations) | best | ratio "
          "| best: K_A, K_B, s_A, s_B | on the box's edge | evaluations |")
    print("|---|---|---|---|---|---|---|---|---|")
    with ProcessPoolExecutor(args.workers) as pool:
        for result in pool.map(run, tasks):
            print(row(result), flush=True)


if __name__ == "__main__":
    main()
