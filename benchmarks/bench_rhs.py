"""Cost of one evaluation of the jitted circuit right-hand side, and its
agreement with a frozen copy of the pre-optimisation code.

The reference below is ``hydrosize/circuits/rhs.py::circuit_rhs`` and the
component laws of ``hydrosize/circuits/components.py`` as of commit 71bde60,
reading the parameter vector's original 63 entries only (the derived
constants appended since are ignored), so both run in one process on the
same vectors.

- agreement: derivative and aux entries, relative 1e-12, over random
  states (end stops, cavitation, every valve branch), states along a
  simulated trajectory and parameter vectors with perturbed valve settings;
- cost: ns per evaluation of N evaluations in a jitted loop over a
  trajectory (with and without aux), best of several repeats, old and new
  interleaved;
- ``simulate`` kernel wall (``result.wall_time_s``), best of 5 after warm-up.

Run: .venv/bin/python benchmarks/bench_rhs.py [--n 1000000] [--repeats 7]
"""
import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosize.circuits import layout as L  # noqa: E402
from hydrosize.circuits.parameters import initial_state, parameter_vector  # noqa: E402
from hydrosize.circuits.rhs import circuit_rhs  # noqa: E402
from hydrosize.sim.integrate import METHODS, integrate  # noqa: E402
from hydrosize.simulation import command_grid, simulate  # noqa: E402
from hydrosize.specs import load_case  # noqa: E402

CASES = ["configs/pocv_high_load.yaml", "configs/cbv_high_load.yaml"]
MAX_STATES = 20_000   # of the trajectory in the timing loops (they stay in L2)


# --- frozen reference (commit 71bde60) -------------------------------------------
@njit
def _orifice_flow(discharge_coeff, area_m2, dp_pa, density_kg_m3, transition_pa):
    if area_m2 <= 0.0:
        return 0.0
    return (discharge_coeff * area_m2 * math.sqrt(2.0 / density_kg_m3) * dp_pa
            / math.sqrt(math.sqrt(dp_pa * dp_pa + transition_pa * transition_pa)))


@njit
def _pocv_effective_pressure(p_valve_pa, p_pilot_pa, p_charge_pa, pilot_ratio):
    pilot = p_pilot_pa - p_charge_pa
    if pilot < 0.0:
        pilot = 0.0
    return pilot_ratio * pilot + (p_charge_pa - p_valve_pa)


@njit
def _pocv_area(p_effective_pa, cracking_pa, full_open_pa, max_area_m2, area_gain_m2_per_pa):
    if p_effective_pa <= cracking_pa:
        return 0.0
    if p_effective_pa >= full_open_pa:
        return max_area_m2
    return min(area_gain_m2_per_pa * (p_effective_pa - cracking_pa), max_area_m2)


@njit
def _clipped_linear_area(p_effective_pa, cracking_pa, area_gain_m2_per_pa, max_area_m2):
    area = area_gain_m2_per_pa * (p_effective_pa - cracking_pa)
    if area <= 0.0:
        return 0.0
    if area >= max_area_m2:
        return max_area_m2
    return area


@njit
def _line_pressure_drop(flow_m3_s, viscous_pa_s_m3, drag_pa_s2_m6):
    return viscous_pa_s_m3 * flow_m3_s + drag_pa_s2_m6 * flow_m3_s * abs(flow_m3_s)


@njit
def _friction_force(v_m_s, p_a_pa, p_b_pa, viscous_n_s_m, coulomb_n_per_pa, preload_n,
                    breakaway_ratio, stribeck_s_m, reg_velocity_m_s):
    coulomb = preload_n + coulomb_n_per_pa * (p_a_pa + p_b_pa)
    stribeck = 1.0 + (breakaway_ratio - 1.0) * math.exp(-stribeck_s_m * abs(v_m_s))
    sign = v_m_s / math.sqrt(v_m_s * v_m_s + reg_velocity_m_s * reg_velocity_m_s)
    return coulomb * stribeck * sign + viscous_n_s_m * v_m_s


@njit
def _load_force(x_m, law, stiffness_n_m, centre_m, constant_n):
    if law == 1:
        return stiffness_n_m * (x_m - centre_m)
    if law == 2:
        return constant_n
    return 0.0


@njit
def _end_stop_force(x_m, v_m_s, half_stroke_m, stiffness_n_m, damping_n_s_m):
    if x_m > half_stroke_m:
        force = -stiffness_n_m * (x_m - half_stroke_m) - damping_n_s_m * v_m_s
        return force if force < 0.0 else 0.0
    if x_m < -half_stroke_m:
        force = stiffness_n_m * (-half_stroke_m - x_m) - damping_n_s_m * v_m_s
        return force if force > 0.0 else 0.0
    return 0.0


@njit
def _effective_bulk_modulus(p_pa, bulk_modulus_pa, cavitation_pa, knee_pa):
    fraction = (p_pa - cavitation_pa) / knee_pa
    if fraction >= 1.0:
        return bulk_modulus_pa
    if fraction <= 1e-3:
        return 1e-3 * bulk_modulus_pa
    return fraction * bulk_modulus_pa


@njit
def _dead_band(u_v, width_v):
    if u_v > width_v:
        return u_v - width_v
    if u_v < -width_v:
        return u_v + width_v
    return 0.0


@njit
def _relief_area(p_pa, setting_pa, override_pa, max_area_m2):
    fraction = (p_pa - setting_pa) / override_pa
    if fraction <= 0.0:
        return 0.0
    if fraction >= 1.0:
        return max_area_m2
    return fraction * max_area_m2


@njit(inline="always")
def _ref_pocv(p_valve, p_pilot, p, block):
    pc = p[L.CHARGE_PRESSURE]
    pe = _pocv_effective_pressure(p_valve, p_pilot, pc, p[block + L.POCV_PILOT])
    area = _pocv_area(pe, p[block + L.POCV_CRACK], p[block + L.POCV_FULL],
                      p[block + L.POCV_AMAX], p[block + L.POCV_GAIN])
    flow = _orifice_flow(p[L.DISCHARGE_COEFF], area, p_valve - pc, p[L.DENSITY],
                         p[L.ORIFICE_TRANSITION])
    return area, flow


@njit(inline="always")
def _ref_relief(p_node, p):
    area = _relief_area(p_node, p[L.RELIEF_SETTING], p[L.RELIEF_OVERRIDE], p[L.RELIEF_AMAX])
    flow = _orifice_flow(p[L.DISCHARGE_COEFF], area, p_node - p[L.CHARGE_PRESSURE],
                         p[L.DENSITY], p[L.ORIFICE_TRANSITION])
    return area, flow


@njit(inline="always")
def _ref_cbv_areas(p_load, p_pilot, p_check_dp, p, block):
    pe = p[block + L.CBV_PILOT] * p_pilot + p_load
    pilot_area = _clipped_linear_area(pe, p[block + L.CBV_CRACK], p[block + L.CBV_GAIN],
                                      p[block + L.CBV_AMAX])
    check_area = _clipped_linear_area(p_check_dp, p[block + L.CBV_CHECK_CRACK],
                                      p[block + L.CBV_CHECK_GAIN], p[block + L.CBV_CHECK_AMAX])
    return pilot_area, check_area


@njit
def reference_rhs(y, u_v, p, dydt, aux, with_aux=True):
    x = y[L.X]
    v = y[L.V]
    p_cap = y[L.P_A]
    p_rod = y[L.P_B]
    q_pump = y[L.Q_PUMP]
    config2 = p[L.CONFIGURATION] == 2.0
    rho = p[L.DENSITY]
    cd = p[L.DISCHARGE_COEFF]
    dp_tr = p[L.ORIFICE_TRANSITION]
    a_cap = p[L.CAP_AREA]
    a_rod = p[L.ROD_AREA]
    if config2:
        p_node_a = y[L.P_NA]
        p_node_b = y[L.P_NB]
    else:
        p_node_a = p_cap
        p_node_b = p_rod
    dydt[L.Q_PUMP] = (p[L.PUMP_GAIN] * _dead_band(u_v, p[L.PUMP_DEAD_BAND]) - q_pump) / p[L.PUMP_TAU]
    q_port = q_pump - p[L.PUMP_LEAKAGE] * (p_node_a - p_node_b)
    area_pocv_a, q_pocv_a = _ref_pocv(p_node_a, p_node_b, p, L.POCV_A)
    area_pocv_b, q_pocv_b = _ref_pocv(p_node_b, p_node_a, p, L.POCV_B)
    area_rv_a, q_rv_a = _ref_relief(p_node_a, p)
    area_rv_b, q_rv_b = _ref_relief(p_node_b, p)
    k_oil = p[L.BULK_MODULUS]
    p_cav = p[L.CAVITATION_PRESSURE]
    knee = p[L.CAVITATION_KNEE]
    volume_cap = p[L.VOLUME_A_MID] + a_cap * x
    volume_rod = p[L.VOLUME_B_MID] - a_rod * x
    k_cap = _effective_bulk_modulus(p_cap, k_oil, p_cav, knee)
    k_rod = _effective_bulk_modulus(p_rod, k_oil, p_cav, knee)
    if config2:
        a3, a5 = _ref_cbv_areas(p_cap, p_node_b, p_node_a - p_cap, p, L.CBV_A)
        a4, a6 = _ref_cbv_areas(p_rod, p_node_a, p_node_b - p_rod, p, L.CBV_B)
        q_cbv_a = _orifice_flow(cd, a3 + a5, p_node_a - p_cap, rho, dp_tr)
        q_cbv_b = _orifice_flow(cd, a4 + a6, p_rod - p_node_b, rho, dp_tr)
        dydt[L.P_A] = k_cap / volume_cap * (q_cbv_a - a_cap * v)
        dydt[L.P_B] = k_rod / volume_rod * (-q_cbv_b + a_rod * v)
        k_na = _effective_bulk_modulus(p_node_a, k_oil, p_cav, knee)
        k_nb = _effective_bulk_modulus(p_node_b, k_oil, p_cav, knee)
        dydt[L.P_NA] = k_na / p[L.LINE_VOLUME_A] * (q_port - q_pocv_a - q_rv_a - q_cbv_a)
        dydt[L.P_NB] = k_nb / p[L.LINE_VOLUME_B] * (-q_port - q_pocv_b - q_rv_b + q_cbv_b)
    else:
        a3 = a4 = a5 = a6 = 0.0
        dydt[L.P_A] = k_cap / volume_cap * (q_port - q_pocv_a - q_rv_a - a_cap * v)
        dydt[L.P_B] = k_rod / volume_rod * (-q_port - q_pocv_b - q_rv_b + a_rod * v)
    hydraulic = p_cap * a_cap - p_rod * a_rod
    friction = _friction_force(v, p_cap, p_rod, p[L.FRICTION_VISCOUS],
                               p[L.FRICTION_COULOMB_PRESSURE], p[L.FRICTION_PRELOAD],
                               p[L.FRICTION_BREAKAWAY_RATIO], p[L.FRICTION_STRIBECK],
                               p[L.FRICTION_REG_VELOCITY])
    load = _load_force(x, p[L.LOAD_LAW], p[L.LOAD_STIFFNESS], p[L.LOAD_CENTRE], p[L.LOAD_FORCE])
    stop = _end_stop_force(x, v, 0.5 * p[L.STROKE], p[L.END_STOP_STIFFNESS], p[L.END_STOP_DAMPING])
    acceleration = (hydraulic - friction - load + stop) / p[L.MASS]
    dydt[L.X] = v
    dydt[L.V] = acceleration
    if not with_aux:
        return
    dp_line = _line_pressure_drop(q_port, p[L.LINE_VISCOUS], p[L.LINE_DRAG])
    aux[L.ACCELERATION] = acceleration
    aux[L.P_PORT_A] = p_node_a + dp_line
    aux[L.P_PORT_B] = p_node_b - dp_line
    aux[L.Q_PORT_A] = q_port
    aux[L.LOAD] = load
    aux[L.HYDRAULIC_FORCE] = hydraulic
    aux[L.AREA_POCV_A] = area_pocv_a
    aux[L.AREA_POCV_B] = area_pocv_b
    aux[L.AREA_CBV_A_PILOT] = a3
    aux[L.AREA_CBV_A_CHECK] = a5
    aux[L.AREA_CBV_B_PILOT] = a4
    aux[L.AREA_CBV_B_CHECK] = a6
    aux[L.AREA_RELIEF_A] = area_rv_a
    aux[L.AREA_RELIEF_B] = area_rv_b
    aux[L.Q_CHARGE] = -(q_pocv_a + q_pocv_b + q_rv_a + q_rv_b)
    aux[L.FRICTION] = friction


# --- drivers --------------------------------------------------------------------
def _make_evaluate(rhs):
    @njit
    def evaluate(states, u, p, dydt_out, aux_out):
        n = states.shape[1]
        dydt = np.empty(n)
        aux = np.empty(L.N_AUX)
        for i in range(states.shape[0]):
            dydt[:] = np.nan
            aux[:] = np.nan
            rhs(states[i], u[i], p, dydt, aux, True)
            dydt_out[i, :] = dydt
            aux_out[i, :] = aux
    return evaluate


def _make_loop(rhs):
    @njit
    def loop(states, u, p, n_evals, with_aux, chained):
        """``n_evals`` evaluations cycling over ``states``. ``chained``: each
        state gets ``0.0 * dydt`` of the previous evaluation added, which
        changes no value but makes every evaluation wait for the one before
        (latency, as in the stages of an RK4 step) instead of overlapping
        (throughput)."""
        m, n = states.shape
        y = np.empty(n)
        dydt = np.zeros(n)
        aux = np.zeros(L.N_AUX)
        total = 0.0
        for k in range(n_evals):
            i = k % m
            if chained:
                dep = 0.0 * dydt[L.V] * dydt[L.P_A]
                for j in range(n):
                    y[j] = states[i, j] + dep
                rhs(y, u[i], p, dydt, aux, with_aux)
            else:
                rhs(states[i], u[i], p, dydt, aux, with_aux)
            total += dydt[L.V] + dydt[L.P_A]
        return total + aux[L.ACCELERATION]
    return loop


evaluate_new, evaluate_ref = _make_evaluate(circuit_rhs), _make_evaluate(reference_rhs)
loop_new, loop_ref = _make_loop(circuit_rhs), _make_loop(reference_rhs)


def trajectory(spec):
    """Every recorded state of the case's run (its own method and step) and the command there."""
    params = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    u_grid, n_steps = command_grid(spec.signal, spec.step_s)
    status, rows, *_rest = integrate(y0, params, u_grid, spec.step_s, n_steps, 1,
                                     METHODS[spec.method], spec.rtol)
    states = _rest[4][:rows]
    return params, np.ascontiguousarray(states), np.ascontiguousarray(u_grid[:rows])


def random_states(params, n_states, rng, n):
    """States spread over (and past) the stroke, the pressure range (a tenth
    in the cavitation knee) and both flow directions."""
    half = 0.5 * params[L.STROKE]
    pc = params[L.CHARGE_PRESSURE]
    y = np.empty((n, n_states))
    y[:, L.X] = rng.uniform(-1.1 * half, 1.1 * half, n)
    y[:, L.V] = rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-7, 0, n)
    y[::17, L.V] = 0.0
    for i in range(L.P_A, n_states):
        if i == L.Q_PUMP:
            continue
        pick = rng.random(n)
        cav, knee = params[L.CAVITATION_PRESSURE], params[L.CAVITATION_KNEE]
        y[:, i] = np.where(pick < 0.3, pc + rng.normal(0, 3e5, n),
                           np.where(pick < 0.4, rng.uniform(cav - knee, cav + 2 * knee, n),
                                    rng.uniform(cav - 5e4, 3.2e7, n)))
        y[::13, i] = pc
    qmax = params[L.PUMP_GAIN] * 10.0
    y[:, L.Q_PUMP] = rng.uniform(-qmax, qmax, n)
    u = rng.uniform(-10.0, 10.0, n)
    u[::7] = 0.0
    return y, u


def perturbed(params, rng, config2):
    """A parameter vector with valve settings scattered over plausible ranges (as a sizing run would)."""
    p = params.copy()
    for block in (L.POCV_A, L.POCV_B):
        p[block + L.POCV_PILOT] = rng.uniform(0.5, 10)
        p[block + L.POCV_CRACK] = rng.uniform(1e5, 2e6)
        p[block + L.POCV_FULL] = p[block + L.POCV_CRACK] + rng.uniform(0, 5e6)
        p[block + L.POCV_AMAX] = rng.choice([0.0, rng.uniform(1e-6, 5e-5)])
        p[block + L.POCV_GAIN] = rng.uniform(1e-13, 1e-10)
    if config2:
        for block in (L.CBV_A, L.CBV_B):
            p[block + L.CBV_PILOT] = rng.uniform(0.5, 10)
            p[block + L.CBV_CRACK] = rng.uniform(1e6, 3e7)
            p[block + L.CBV_GAIN] = rng.uniform(1e-13, 1e-10)
            p[block + L.CBV_AMAX] = rng.uniform(1e-6, 5e-5)
            p[block + L.CBV_CHECK_CRACK] = rng.uniform(1e4, 5e5)
            p[block + L.CBV_CHECK_GAIN] = rng.uniform(1e-12, 1e-10)
            p[block + L.CBV_CHECK_AMAX] = rng.uniform(1e-6, 5e-5)
    p[L.LOAD_LAW] = rng.integers(0, 3)
    p[L.LOAD_FORCE] = rng.uniform(-5e3, 5e3)
    return p


def _worst(new, ref):
    """Largest |new - ref| / |ref| (inf where they differ at ref == 0 or in NaN-ness)."""
    same = (new == ref) | (np.isnan(new) & np.isnan(ref))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(same, 0.0, np.abs(new - ref) / np.abs(ref))
    rel[np.isnan(rel)] = np.inf
    return float(rel.max()) if rel.size else 0.0


def agreement(params, states, u, label):
    n = states.shape[0]
    d_new, d_ref = np.empty((n, states.shape[1])), np.empty((n, states.shape[1]))
    a_new, a_ref = np.empty((n, L.N_AUX)), np.empty((n, L.N_AUX))
    evaluate_new(states, u, params, d_new, a_new)
    evaluate_ref(states, u, params, d_ref, a_ref)
    worst_d, worst_a = _worst(d_new, d_ref), _worst(a_new, a_ref)
    exact = np.mean(np.all(d_new == d_ref, axis=1) & np.all(a_new == a_ref, axis=1))
    print(f"  {label:34s} {n:6d} states: worst rel. diff dydt {worst_d:.2e}, aux {worst_a:.2e}; "
          f"bit-identical {100 * exact:.1f} %")
    return max(worst_d, worst_a)


def ns_per_eval(loop, states, u, p, n_evals, with_aux, chained):
    started = time.perf_counter()
    loop(states, u, p, n_evals, with_aux, chained)
    return (time.perf_counter() - started) / n_evals * 1e9


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--no-simulate", action="store_true")
    args = parser.parse_args()
    rng = np.random.default_rng(20240601)
    worst = 0.0
    print("agreement with the frozen reference (relative, 1e-12 required):")
    data = {}
    for path in CASES:
        spec = load_case(ROOT / path).spec
        config2 = spec.circuit.configuration == 2
        params, states, u = trajectory(spec)
        data[path] = (spec, params, states, u)
        name = Path(path).stem
        worst = max(worst, agreement(params, states, u, f"{name} trajectory"))
        ys, us = random_states(params, states.shape[1], rng, 4000)
        worst = max(worst, agreement(params, ys, us, f"{name} random"))
        for k in range(5):
            pk = perturbed(params, rng, config2)
            ys, us = random_states(pk, states.shape[1], rng, 2000)
            worst = max(worst, agreement(pk, ys, us, f"{name} perturbed valves #{k}"))
    print(f"worst relative difference: {worst:.2e} ({'OK' if worst <= 1e-12 else 'FAIL'})\n")

    print(f"ns per evaluation, {args.n} evaluations cycling over (at most {MAX_STATES} states of) the "
          f"trajectory, best of {args.repeats}, old and new interleaved:")
    for path, (spec, params, states, u) in data.items():
        stride = max(1, states.shape[0] // MAX_STATES)
        states, u = np.ascontiguousarray(states[::stride]), np.ascontiguousarray(u[::stride])
        for chained in (False, True):
            for with_aux in (False, True):
                for loop in (loop_ref, loop_new):
                    loop(states, u, params, 1000, with_aux, chained)
                best = {"old": math.inf, "new": math.inf}
                for _ in range(args.repeats):
                    for name, loop in (("old", loop_ref), ("new", loop_new)):
                        best[name] = min(best[name], ns_per_eval(loop, states, u, params, args.n, with_aux,
                                                                 chained))
                mode = "latency" if chained else "throughput"
                print(f"  {Path(path).stem:16s} {mode:10s} aux={str(with_aux):5s} old {best['old']:6.1f} ns, "
                      f"new {best['new']:6.1f} ns ({100 * (1 - best['new'] / best['old']):+.0f} %)")
    if args.no_simulate:
        return
    print("\nsimulate() kernel wall, best of 5 after warm-up (this code only):")
    for path, (spec, *_unused) in data.items():
        case = load_case(ROOT / path)
        simulate(case)
        walls = [simulate(case).wall_time_s for _ in range(5)]
        print(f"  {Path(path).stem:16s} {spec.method:6s} {min(walls):.4f} s")


if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    main()
