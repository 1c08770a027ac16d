"""One co-design run against the sequential chain (issue 18), with its cost.

Runs `codesign` on a shipped case (both chains, on 2 cores by default) and reports the
wall time, the candidate circuits evaluated, and the cost of one candidate: a
closed-loop evaluation of the scheduled loop over the verify grid, timed on its own in
this process. The comparison table is the stage's report.

``--redesign round`` runs it with the controllers designed once a round instead of for
every candidate (``codesign.redesign``), for the comparison in docs/codesign.md.

Run: .venv/bin/python benchmarks/bench_codesign.py [--case configs/cbv_codesign.yaml] [--workers 2]
     [--redesign candidate|round]
Results go in docs/closed-loop.md ("Co-design against the sequential chain") and docs/benchmarks.md.
"""
import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosize.codesign import run_codesign  # noqa: E402
from hydrosize.executors import available_cores  # noqa: E402
from hydrosize.specs import load_case  # noqa: E402

TARGET_S = 20 * 60.0     # issue 30: a redesign per candidate in 20 minutes a case


def candidate_cost_s(result, repeats=3) -> float:
    """Seconds for one candidate circuit: the co-design's loop over the verify grid, once."""
    from hydrosize.closedloop.run import closed_loop_runs, loop_settings

    loop = result.chain("co-design").verification.closed_loop
    spec = loop.spec
    settings = loop_settings(spec)
    closed_loop_runs(spec, loop.sampled, loop.retraction, settings)  # warm
    started = time.perf_counter()
    for _ in range(repeats):
        closed_loop_runs(spec, loop.sampled, loop.retraction, settings)
    return (time.perf_counter() - started) / repeats


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--case", default=str(ROOT / "configs" / "cbv_codesign.yaml"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=None, help="also write the codesign.h5 here")
    parser.add_argument("--redesign", choices=("candidate", "round"), default=None,
                        help="override codesign.redesign (default: the case's)")
    args = parser.parse_args()
    print(f"cores available: {available_cores()}, workers: {args.workers}, load average: "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    case = load_case(args.case)
    if args.redesign is not None:
        from hydrosize.specs import LoadedCase

        data = case.spec.model_dump(mode="json")
        data["codesign"]["redesign"] = args.redesign
        case = LoadedCase(type(case.spec).model_validate(data), case.path)
    print(f"codesign.redesign: {case.spec.codesign.redesign}")
    started = time.perf_counter()
    result = run_codesign(case, workers=args.workers)
    wall = time.perf_counter() - started
    if args.out:
        result.write(args.out)
    print("\n".join(result.summary()))
    ours = result.chain("co-design")
    print("co-design steps:\n  " + "\n  ".join(ours.step_lines()))
    cost = candidate_cost_s(result)
    runs = len(ours.verification.closed_loop.runs)
    print(f"\n{case.name}: {wall:.0f} s in all ({wall / TARGET_S:.2f} of the 20 min target) on {args.workers} "
          f"worker(s); the co-design evaluated {ours.evaluations} candidate circuits in {ours.wall_time_s:.0f} s; "
          f"one candidate ({runs} closed-loop runs of {case.spec.closed_loop.duration_s:g} s) costs {cost:.2f} s "
          f"in one process")


if __name__ == "__main__":
    main()
