"""Speed of `simulate`: simulated seconds per wall second on one core for
the three integrators (RKC, TR-BDF2 and RK4) at their default steps, the
right-hand-side evaluations per simulated millisecond (independent of the
machine's load), their errors in RMS velocity and RMS jerk against a fine
reference, the ratio against scipy's solve_ivp (LSODA, with the same jitted
right-hand side) at equal accuracy, and the CLI's wall time with a warm
numba cache.

Each kernel's wall time is the best of ``ROUNDS`` runs, taken in rounds
that run every case and method once, so each best is drawn from the whole
length of the benchmark: the VM's neighbours slow single runs by up to 2x
for seconds at a time. "Equal accuracy": LSODA's ``rtol`` is tightened
until its errors in RMS velocity and in RMS jerk are both no larger than
the method's (or below 1e-6).

With ``--valve-dynamics`` every case runs with its valves second order (the
spec's defaults: 100 Hz, damping 0.7, a 2 ms pilot lag on the POCVs; the CBVs'
pilots unlagged, docs/model.md "Valve dynamics"), at each method's default step.

Run: make bench   (or .venv/bin/python benchmarks/bench_simulate.py [--valve-dynamics [--poppet-hz 300
     --poppet-damping 1]] [case ...])
Results go in docs/benchmarks.md.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosize.circuits.parameters import initial_state, parameter_vector, state_names  # noqa: E402
from hydrosize.sim import metrics  # noqa: E402
from hydrosize.sim.integrate import METHODS as METHOD_CODES, integrate, rhs_at  # noqa: E402
from hydrosize.simulation import command_grid, simulate  # noqa: E402
from hydrosize.specs import load_case  # noqa: E402

CASES = ["pocv_high_load", "pocv_low_load", "cbv_high_load", "cbv_low_load"]
METHODS = ["rkc", "trbdf2", "rk4"]
LSODA_RTOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9)


def with_solver(spec, **solver):
    return spec.model_copy(update={"solver": spec.solver.model_copy(update=solver)})


ROUNDS = 25


def best_walls(specs, rounds=ROUNDS):
    """Best kernel wall time of each spec over ``rounds`` rounds (after a warm-up), and
    each spec's last result."""
    results = [simulate(spec) for spec in specs]
    best = [float("inf")] * len(specs)
    for _ in range(rounds):
        for k, spec in enumerate(specs):
            results[k] = simulate(spec)
            best[k] = min(best[k], results[k].wall_time_s)
    return best, results


def rhs_per_ms(spec):
    """Right-hand-side evaluations per simulated millisecond of the whole run."""
    params = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    u_grid, n_steps = command_grid(spec.signal, spec.step_s)
    counts = integrate(y0, params, u_grid, spec.step_s, n_steps, spec.record_every,
                       METHOD_CODES[spec.method], spec.rtol or 0.0)[9]
    evaluations = 4 * n_steps if spec.method == "rk4" else counts[0]
    return evaluations / (n_steps * spec.step_s * 1e3)


def lsoda(spec, rtol, t_out):
    """LSODA on the same right-hand side and command; (wall, v, rms jerk) or None if it failed."""
    params = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    u_grid, _ = command_grid(spec.signal, spec.step_s)
    scale = {"x": 1e-9, "v": 1e-9, "Q_pump": 1e-12}     # pressures 1 Pa; a poppet's lift and lift rate 1e-9
    atol = np.array([scale.get(n, 1e-9 if ".lift" in n else 1.0) for n in state_names(params)]) * (rtol / 1e-9)
    started = time.perf_counter()
    sol = solve_ivp(lambda t, y: rhs_at(t, y, params, u_grid, spec.step_s), (0.0, t_out[-1]), y0,
                    method="LSODA", rtol=rtol, atol=atol, t_eval=t_out, max_step=5e-3)
    wall = time.perf_counter() - started
    if not sol.success:
        return None
    a = np.array([rhs_at(t, y, params, u_grid, spec.step_s)[1] for t, y in zip(sol.t, sol.y.T)])
    m = spec.metrics
    j = metrics.jerk(a, spec.solver.output_rate_hz, m.jerk_filter, m.jerk_cutoff_hz, m.jerk_filter_order)
    return wall, sol.y[1], metrics.rms(j)


def rel_error(value, reference):
    return abs(value / reference - 1.0)


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def with_dynamic_valves(spec, **dynamics):
    """``spec`` with every valve's poppet second order (the POCVs' pilots lagged by the default, the CBVs' not),
    at the spec's defaults or the ``dynamics`` given (``natural_frequency_hz``, ``damping_ratio``)."""
    data = spec.model_dump(mode="json")
    for name in ("pocv_a", "pocv_b", "cbv_a", "cbv_b"):
        if name in data["circuit"]:
            lag = data["circuit"][name]["dynamics"]["pilot_time_constant_s"] if name.startswith("pocv") else 0.0
            data["circuit"][name]["dynamics"].update(model="second_order", pilot_time_constant_s=lag, **dynamics)
    data["solver"]["method"] = None       # the defaults for dynamic valves
    return type(spec).model_validate(data)


def main():
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    parser = argparse.ArgumentParser(description="Speed of simulate on the shipped cases (docs/benchmarks.md).")
    parser.add_argument("cases", nargs="*", metavar="case",
                        help=f"shipped cases to run (default all: {', '.join(CASES)})")
    parser.add_argument("--valve-dynamics", action="store_true", help="every valve second order")
    parser.add_argument("--poppet-hz", type=float, help="with --valve-dynamics: the poppets' natural frequency, Hz "
                                                         "(default: the spec's)")
    parser.add_argument("--poppet-damping", type=float, help="with --valve-dynamics: their damping ratio "
                                                              "(default: the spec's)")
    args = parser.parse_args()
    poppet = {key: value for key, value in (("natural_frequency_hz", args.poppet_hz),
                                            ("damping_ratio", args.poppet_damping)) if value is not None}
    unknown = [name for name in args.cases if name not in CASES]
    if unknown:
        parser.error(f"no shipped case {', '.join(unknown)}; the cases are {', '.join(CASES)}")
    dynamic, cases = args.valve_dynamics, args.cases or CASES
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, machine {os.uname().machine}, "
          f"{os.cpu_count()} cores\n")
    print("| case | method | step (s) | rtol | RHS / ms | wall (s) | x real time | RMS-v error | RMS-jerk error | "
          "LSODA rtol | LSODA RMS-v error | LSODA RMS-jerk error | LSODA wall (s) | speed-up vs LSODA |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    runs = []          # (name, method, spec, v_ref, jerk_ref)
    for name in cases:
        case = load_case(ROOT / "configs" / f"{name}.yaml").spec
        if dynamic:
            case = with_dynamic_valves(case, **poppet)
        # Reference: RK4 at an eighth of its default step.
        rk4_step = with_solver(case, method="rk4").step_s
        reference = simulate(with_solver(case, method="rk4", step_s=rk4_step / 8))
        for method in METHODS:
            runs.append((name, method, case.method, with_solver(case, method=method),
                         rms(reference.v), reference.rms_jerk))
    walls, results = best_walls([run[3] for run in runs])
    lsoda_runs = {}
    for (name, method, default_method, spec, v_ref, jerk_ref), wall, result in zip(runs, walls, results):
        error_v = rel_error(rms(result.v), v_ref)
        error_j = rel_error(result.rms_jerk, jerk_ref)
        chosen = None
        for rtol in LSODA_RTOLS:
            if (name, rtol) not in lsoda_runs:
                lsoda_runs[name, rtol] = lsoda(spec, rtol, result.t)
            run = lsoda_runs[name, rtol]
            if run is None:
                continue
            chosen = (rtol, *run)
            if (rel_error(rms(run[1]), v_ref) <= max(error_v, 1e-6)
                    and rel_error(run[2], jerk_ref) <= max(error_j, 1e-6)):
                break
        lsoda_rtol, lsoda_wall, lsoda_v, lsoda_jerk = chosen
        simulated = result.t[-1]
        rtol_text = f"{spec.rtol:g}" if spec.rtol is not None else "-"
        default = " (default)" if method == default_method else ""
        print(f"| {name} | {method}{default} | {spec.step_s:g} | {rtol_text} | {rhs_per_ms(spec):.1f} | {wall:.4f} | "
              f"{simulated / wall:.0f} | {error_v:.1e} | {error_j:.1e} | {lsoda_rtol:g} | "
              f"{rel_error(rms(lsoda_v), v_ref):.1e} | {rel_error(lsoda_jerk, jerk_ref):.1e} | "
              f"{lsoda_wall:.2f} | {lsoda_wall / wall:.0f}x |", flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        command = [str(Path(sys.executable).parent / "hydrosize"), "simulate",
                   str(ROOT / "configs" / "cbv_high_load.yaml"), "--out", str(Path(tmp) / "sim.h5")]
        subprocess.run(command, check=True, capture_output=True)          # warm the cache
        walls = []
        for _ in range(3):
            started = time.perf_counter()
            subprocess.run(command, check=True, capture_output=True)
            walls.append(time.perf_counter() - started)
        print(f"\n`hydrosize simulate configs/cbv_high_load.yaml` with a warm numba cache: "
              f"{min(walls):.2f} s wall (best of 3, start-up included)")


if __name__ == "__main__":
    main()
