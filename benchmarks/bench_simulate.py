"""Speed of `simulate`: simulated seconds per wall second on one core, the
ratio against scipy's solve_ivp (LSODA, with the same jitted right-hand
side) at equal accuracy, and the CLI's wall time with a warm numba cache.

Run: make bench   (or .venv/bin/python benchmarks/bench_simulate.py)
Results go in docs/benchmarks.md.
"""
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

from hydrosize.circuits.parameters import initial_state, parameter_vector  # noqa: E402
from hydrosize.simulation import command_grid, run_kernel  # noqa: E402
from hydrosize.sim.integrate import rhs_at  # noqa: E402
from hydrosize.specs import load_case  # noqa: E402

CASES = ["pocv_high_load", "cbv_high_load"]


def rk4(spec, step_s):
    params = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    u_grid, n_steps = command_grid(spec.signal, step_s)
    record_every = int(round(1.0 / (spec.solver.output_rate_hz * step_s)))
    started = time.perf_counter()
    states, _, _ = run_kernel(params, y0, u_grid, step_s, n_steps, record_every)
    return time.perf_counter() - started, states


def lsoda(spec, rtol, t_out):
    params = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    u_grid, _ = command_grid(spec.signal, spec.step_s)
    atol = np.array([1e-9, 1e-9, 1.0, 1.0, 1e-12, 1.0, 1.0])[: y0.size] * (rtol / 1e-9)
    started = time.perf_counter()
    sol = solve_ivp(lambda t, y: rhs_at(t, y, params, u_grid, spec.step_s), (0.0, t_out[-1]), y0,
                    method="LSODA", rtol=rtol, atol=atol, t_eval=t_out, max_step=5e-3)
    return time.perf_counter() - started, sol


def rel_error(v, v_ref):
    """Error in RMS velocity, the quantity the convergence test bounds.

    Pointwise errors are no fair measure here: where a valve chatters, a
    tiny difference shifts the phase of the limit cycle."""
    return abs(float(np.sqrt(np.mean(v ** 2)) / np.sqrt(np.mean(v_ref ** 2))) - 1.0)


def main():
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, machine {os.uname().machine}, "
          f"{os.cpu_count()} cores\n")
    print("| case | step (s) | simulated (s) | RK4 wall (s) | x real time | RK4 RMS-v error | "
          "LSODA rtol | LSODA RMS-v error | LSODA wall (s) | RK4 speed-up |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in CASES:
        spec = load_case(ROOT / "configs" / f"{name}.yaml").spec
        step = spec.step_s
        rk4(spec, step)                                    # warm-up (compile or cache load)
        wall = min(rk4(spec, step)[0] for _ in range(3))
        _, states = rk4(spec, step)
        _, reference = rk4(spec, step / 8)
        t_out = np.arange(states.shape[0]) / spec.solver.output_rate_hz
        error = rel_error(states[:, 1], reference[:, 1])
        chosen = None
        for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
            lsoda_wall, sol = lsoda(spec, rtol, t_out)
            lsoda_error = rel_error(sol.y[1], reference[:, 1]) if sol.success else float("inf")
            chosen = (rtol, lsoda_error, lsoda_wall)
            if lsoda_error <= max(error, 1e-6):
                break
        rtol, lsoda_error, lsoda_wall = chosen
        simulated = t_out[-1]
        print(f"| {name} | {step:g} | {simulated:g} | {wall:.3f} | {simulated / wall:.0f} | {error:.1e} | "
              f"{rtol:g} | {lsoda_error:.1e} | {lsoda_wall:.2f} | {lsoda_wall / wall:.0f}x |")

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
