"""The controller scheduled by direction against the single controller (issue 18).

Each direction's family is the circuit linearised in steady motion at --speed
(identify.linearised), and QFT designs a controller and prefilter on it with the
case's qft section; the single controller is designed the same way on both
directions' plants together. Both loops run on the nonlinear circuit over loads x
reference steps, and each direction's runs are compared on the closed-loop metrics.

Run: .venv/bin/python benchmarks/bench_scheduled.py [--case configs/cbv_codesign.yaml] [--speed 0.03]
Results go in docs/closed-loop.md ("Scheduled against single").
"""
import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from hydrosize.closedloop import run_closed_loop  # noqa: E402
from hydrosize.closedloop.run import RETRACTION_INPUT  # noqa: E402
from hydrosize.codesign import closed_loop_score  # noqa: E402
from hydrosize.codesign.chain import design_on  # noqa: E402
from hydrosize.specs import LoadedCase, load_case  # noqa: E402

LOADS_KG = [0, 122, 245, 368]
REFERENCES_M_S = [0.015, -0.015, 0.03, -0.03, 0.045, -0.045]


def _replaced(spec, **sections):
    data = spec.model_dump(mode="json")
    data.update(sections)
    return type(spec).model_validate(data)


def design(case, direction, speed):
    section = case.spec.identify.model_dump(mode="json")
    section.update(linearised=True, direction=direction, asymmetric=None, measured=None, mean_speed_m_s=speed,
                   loads_kg=LOADS_KG)
    return design_on(case, case.spec, section, direction or "both")


def loop(case, qft, retraction=None):
    section = case.spec.closed_loop.model_dump(mode="json")
    section.update(loads_kg=LOADS_KG, references_m_s=REFERENCES_M_S, qft_artefact=None, controller=None,
                   prefilter=None, retraction=None)
    inputs = {"qft-design": qft} if retraction is None else {"qft-design": qft, RETRACTION_INPUT: retraction}
    return run_closed_loop(LoadedCase(_replaced(case.spec, closed_loop=section), case.path), inputs=inputs)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--case", default=str(ROOT / "configs" / "cbv_codesign.yaml"))
    parser.add_argument("--speed", type=float, default=0.03, help="the linearisation's speed, m/s")
    args = parser.parse_args()
    case = load_case(args.case)
    weights, duration = case.spec.optimize.closed_loop_weights, case.spec.closed_loop.duration_s
    designs = {}
    for direction in ("extension", "retraction", None):
        started = time.perf_counter()
        designs[direction] = design(case, direction, args.speed)[0]
        result = designs[direction]
        print(f"{direction or 'both directions'}: {result.summary()[0].split(';')[0]}; "
              f"{time.perf_counter() - started:.0f} s")
        print("   " + result.summary()[1].strip())
    loops = {"single": loop(case, designs[None]),
             "scheduled": loop(case, designs["extension"], designs["retraction"])}
    print(f"\n{case.name}: loads {LOADS_KG} kg, steps {REFERENCES_M_S} m/s, families linearised at {args.speed} m/s")
    print("| direction | loop | mean score | worst score | inside the envelope | mean violation (mm/s) | "
          "mean settling (s) | mean overshoot (%) | mean RMS error (mm/s) | mean RMS jerk (m/s^3) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for direction, sign in (("extension", 1), ("retraction", -1)):
        for name, result in loops.items():
            runs = [r for r in result.runs if sign * r.reference_step_m_s > 0]
            scores = np.array([closed_loop_score(r, weights, duration) for r in runs])
            m = {k: np.array([r.metrics[k] for r in runs]) for k in
                 ("envelope_violation_m_s", "settling_time_s", "overshoot_pct", "rms_error_m_s", "rms_jerk_m_s3")}
            inside = sum(bool(r.metrics.get("inside_envelope")) for r in runs)
            print(f"| {direction} | {name} | {scores.mean():.3g} | {scores.max():.3g} | {inside} of {len(runs)} | "
                  f"{1e3 * m['envelope_violation_m_s'].mean():.3g} | {np.nanmean(m['settling_time_s']):.3g} | "
                  f"{m['overshoot_pct'].mean():.3g} | {1e3 * m['rms_error_m_s'].mean():.3g} | "
                  f"{m['rms_jerk_m_s3'].mean():.3g} |")


if __name__ == "__main__":
    main()
