"""Valve dynamics (``circuit.<valve>.dynamics``): a static model is the static
law bit for bit; a poppet is a damped oscillator held by its seat, and with
hysteresis reseats below where it opened; a stiff fast poppet converges to
the static law; the integrators carry the new states as accurately as the
circuit's own (LSODA, the step halved, the plain-Python path)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import make_spec, run
from hydrosize.circuits import layout as L
from hydrosize.circuits.components import (
    CONTACT_FREQUENCY_RATIO, held_pressure_rate, pocv_area, poppet_acceleration, poppet_equilibrium_lift,
)
from hydrosize.circuits.parameters import initial_state, parameter_vector, state_count, state_names
from hydrosize.circuits.rhs import circuit_rhs
from hydrosize.errors import SimulationDiverged
from hydrosize.simulation import command_grid, run_kernel, simulate
from hydrosize.sim.integrate import rhs_at
from hydrosize.specs.params import with_values

STEP = {"kind": "step", "amplitude_v": 2.0, "start_s": 0.05, "duration_s": 1.0}
# Extends, then retracts through the POCVs' switching (the pilot-ratio findings' regime).
REVERSING = {"kind": "multistep", "amplitude_v": 2.0, "levels": [0.0, 1.0, -1.0], "hold_s": 0.5, "ramp_s": 0.05}


def _valves(configuration):
    return ["pocv_a", "pocv_b"] + (["cbv_a", "cbv_b"] if configuration == 2 else [])


def dynamic_spec(configuration, mass_kg=245.0, signal=None, solver=None, **dynamics):
    """A case whose valves all move: 100 Hz, damping 0.7, and a 2 ms pilot lag on the POCVs unless
    ``dynamics`` says otherwise (the CBVs' pilots unlagged: a lagged CBV pilot chatters)."""
    circuit = {}
    for name in _valves(configuration):
        values = {"model": "second_order", "natural_frequency_hz": 100.0, "damping_ratio": 0.7,
                  "pilot_time_constant_s": 0.002 if name.startswith("pocv") else 0.0}
        circuit[name] = {"dynamics": {**values, **dynamics}}
    return make_spec(configuration, mass_kg, signal=signal or STEP, circuit=circuit,
                     solver=solver or {})


def _rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


@pytest.mark.parametrize("configuration", [1, 2])
def test_the_static_model_is_the_static_law_bit_for_bit(configuration):
    plain = make_spec(configuration, 245.0, signal=REVERSING)
    odd = {"model": "static", "natural_frequency_hz": 7.0, "damping_ratio": 3.0, "pilot_time_constant_s": 0.5}
    marked = make_spec(configuration, 245.0, signal=REVERSING,
                       circuit={name: {"dynamics": odd} for name in _valves(configuration)})
    assert state_count(marked.circuit) == (5 if configuration == 1 else 7)
    a, b = simulate(plain), simulate(marked)
    for name in ("x", "v", "p_A", "p_B", "a", "jerk"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_the_dynamic_valves_states_follow_the_circuits_own_and_are_named():
    spec = make_spec(2, 245.0, circuit={
        "pocv_b": {"dynamics": {"model": "second_order", "pilot_time_constant_s": 0.0}},
        "cbv_a": {"dynamics": {"model": "second_order", "pilot_time_constant_s": 0.01, "hysteresis_pa": 3e5}}})
    p = parameter_vector(spec.circuit, spec.load)
    assert state_names(p) == ("x", "v", "p_A", "p_B", "Q_pump", "p_a", "p_b", "pocv_b.lift", "pocv_b.lift_rate",
                              "cbv_a.lift", "cbv_a.lift_rate", "cbv_a.pilot_pressure", "cbv_a.held_opening")
    assert state_count(spec.circuit) == 13 == initial_state(spec.circuit, spec.load, spec.initial).size


@pytest.mark.parametrize("damping_ratio", [0.3, 1.0, 2.5])
def test_a_free_poppet_moves_as_a_damped_oscillator(damping_ratio):
    omega, start, balance = 2 * math.pi * 80.0, 0.2, 0.6     # within the stroke: no contact
    t = np.linspace(0.0, 0.05, 201)
    sol = solve_ivp(lambda _, y: [y[1], poppet_acceleration(y[0], y[1], balance, omega, damping_ratio)],
                    (0, t[-1]), [start, 0.0], t_eval=t, rtol=1e-10, atol=1e-12)
    # The step response of z'' + 2 zeta w z' + w^2 z = w^2 z_eq from rest.
    zeta = damping_ratio
    if zeta < 1.0:
        wd = omega * math.sqrt(1 - zeta ** 2)
        shape = np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta * omega / wd * np.sin(wd * t))
    elif zeta == 1.0:
        shape = np.exp(-omega * t) * (1 + omega * t)
    else:
        r1, r2 = -omega * (zeta - math.sqrt(zeta ** 2 - 1)), -omega * (zeta + math.sqrt(zeta ** 2 - 1))
        shape = (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r2 - r1)
    expected = balance + (start - balance) * shape
    assert np.max(np.abs(sol.y[0] - expected)) < 1e-6


def test_the_seat_holds_a_pressed_poppet_without_a_bounce():
    omega, balance = 2 * math.pi * 100.0, -2.0     # pressed shut by twice its opening range
    sol = solve_ivp(lambda _, y: [y[1], poppet_acceleration(y[0], y[1], balance, omega, 0.7)],
                    (0, 0.1), [0.5, 0.0], max_step=1e-5, rtol=1e-9, atol=1e-12)
    lift = sol.y[0]
    first_contact = np.argmax(lift < 0.0)
    assert first_contact > 0 and np.all(lift[first_contact:] < 0.0)     # once seated it stays seated
    # At rest the seat's spring takes the closing force: z = z_eq w^2 / (w^2 + w_c^2).
    assert lift[-1] == pytest.approx(balance / (1 + CONTACT_FREQUENCY_RATIO ** 2), rel=1e-4)


@pytest.mark.parametrize("hysteresis", [0.0, 3e4])
@pytest.mark.parametrize("configuration", [1, 2])
def test_dynamic_valves_start_at_rest_where_the_static_law_puts_them(configuration, hysteresis):
    spec = dynamic_spec(configuration, 41.0, hysteresis_pa=hysteresis)
    p = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    static = make_spec(configuration, 41.0)
    ps = parameter_vector(static.circuit, static.load)
    aux_static, aux = np.empty(L.N_AUX), np.empty(L.N_AUX)
    dydt = np.empty(y0.size)
    own = y0[:state_count(static.circuit)]
    dydt_static = np.empty(own.size)
    circuit_rhs(own, 0.0, ps, dydt_static, aux_static)
    circuit_rhs(y0, 0.0, p, dydt, aux)
    names = state_names(p)
    for name in _valves(configuration):
        lift = names.index(f"{name}.lift")
        assert dydt[lift] == 0.0 and 0.0 <= y0[lift] <= 1.0
        if 0.0 < y0[lift] < 1.0:
            assert abs(dydt[lift + 1]) < 1e-6 * p[L.DYN_POCV_A + L.DYN_OMEGA] ** 2
        if f"{name}.pilot_pressure" in names:
            assert dydt[names.index(f"{name}.pilot_pressure")] == 0.0
        assert (f"{name}.held_opening" in names) == (hysteresis > 0)
        if hysteresis:
            assert dydt[names.index(f"{name}.held_opening")] == pytest.approx(0.0, abs=1e-9)
    # The valves' areas, hence every flow and the circuit's own derivatives, are the static law's.
    for index in (L.AREA_POCV_A, L.AREA_POCV_B, L.AREA_CBV_A_PILOT, L.AREA_CBV_B_PILOT):
        assert aux[index] == pytest.approx(aux_static[index], rel=1e-12, abs=1e-15)
    assert np.allclose(dydt[:own.size], dydt_static, rtol=1e-12, atol=1e-9)


def _ramped_poppet(hysteresis_pa, full_open_pa=7.28e5, peak_pa=9e5, period_s=4.0, omega=2 * math.pi * 100.0):
    """A POCV-sized poppet (the spec's defaults; ``full_open_pa`` at or below cracking: snap-open) under
    an effective pressure ramped from 0 up to ``peak_pa`` and back: the time, the pressure and the lift."""
    crack, gain, max_area = 2e5, 8.33e-11, 0.44e-4

    def pressure(t):
        return peak_pa * (1 - abs(2 * t / period_s - 1))

    def rhs(t, y):
        held = y[2]
        balance = poppet_equilibrium_lift(pocv_area(held, crack, full_open_pa, max_area, gain), held, crack, gain,
                                          max_area)
        return [y[1], poppet_acceleration(y[0], y[1], balance, omega, 1.0),
                held_pressure_rate(pressure(t), held, hysteresis_pa, CONTACT_FREQUENCY_RATIO * omega)]

    t = np.linspace(0.0, period_s, 40001)
    # BDF: LSODA's difference Jacobian turns the denormal lift rate of a poppet at rest on its stop into nan.
    sol = solve_ivp(rhs, (0.0, period_s), [0.0, 0.0, 0.0], t_eval=t, max_step=1e-3,
                    rtol=1e-8, atol=[1e-10, 1e-8, 1e-3], method="BDF")
    assert sol.success
    return t, pressure(t), sol.y[0]


@pytest.mark.parametrize("hysteresis", [0.0, 3e4, 8e4])
def test_a_hysteretic_poppet_opens_at_cracking_and_reseats_the_hysteresis_below_it(hysteresis):
    t, pe, lift = _ramped_poppet(hysteresis)
    crack, ramp_pa = 2e5, 0.44e-4 / 8.33e-11        # cracking, and the pressure rise to full stroke
    rising, falling = t < t[-1] / 2, t > t[-1] / 2
    opened = pe[rising][np.argmax(lift[rising] > 0.1)]
    reseated = pe[falling][np.argmax(lift[falling] < 0.1)]
    # Quasi-static (the ramp is slow against 100 Hz): a tenth of the stroke a tenth of the ramp
    # above cracking going up, and that far above the reseat pressure coming down.
    assert opened == pytest.approx(crack + 0.1 * ramp_pa, abs=3e3)
    assert reseated == pytest.approx(crack - hysteresis + 0.1 * ramp_pa, abs=3e3)
    # Inside the band the poppet stays where it is, instead of creeping: fully open at the peak,
    # still fully open once the pressure has fallen by less than the hysteresis below full opening.
    if hysteresis:
        held = falling & (pe < crack + ramp_pa) & (pe > crack + ramp_pa - 0.9 * hysteresis)
        assert held.any() and np.all(lift[held] > 0.999)


def test_a_hysteretic_snap_open_poppet_holds_its_full_stroke_down_to_the_reseat_pressure():
    # Full opening at or below cracking: the static law jumps to A_max at cracking (eq. 3.10 as
    # written). The friction holds the whole stroke until the pressure is the hysteresis below it.
    crack, hysteresis = 2e5, 3e4
    t, pe, lift = _ramped_poppet(hysteresis, full_open_pa=1.5e5)
    rising, falling = t < t[-1] / 2, t > t[-1] / 2
    assert pe[rising][np.argmax(lift[rising] > 0.5)] == pytest.approx(crack, abs=3e3)
    assert pe[falling][np.argmax(lift[falling] < 0.5)] == pytest.approx(crack - hysteresis, abs=3e3)
    between = falling & (pe < crack - 0.1 * hysteresis) & (pe > crack - 0.9 * hysteresis)
    assert between.any() and np.all(lift[between] > 0.99)


@pytest.mark.parametrize("configuration", [1, 2])
def test_a_stiff_fast_poppet_converges_to_the_static_law(configuration):
    solver = {"method": "trbdf2", "step_s": 2.5e-4}
    static = simulate(make_spec(configuration, 245.0, signal=REVERSING, solver=solver))
    errors = []
    for frequency_hz in (50.0, 200.0, 800.0):
        r = simulate(dynamic_spec(configuration, signal=REVERSING, solver=solver, natural_frequency_hz=frequency_hz,
                                  damping_ratio=1.0, pilot_time_constant_s=0.0))
        errors.append(_rms(r.v - static.v) / _rms(static.v))
    # First order in 1 / w: a poppet four times faster lags a quarter as far behind the static law.
    assert errors[0] > 2.5 * errors[1] > 6.0 * errors[2]
    assert errors[2] < 5e-3


def _lsoda(spec, t_out):
    params = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    u_grid, _ = command_grid(spec.signal, spec.step_s)
    names = state_names(params)
    atol = np.array([1e-9 if n in ("x", "v") else 1e-12 if n == "Q_pump" else 1e-7 if "lift" in n else 1.0
                     for n in names])
    sol = solve_ivp(lambda t, y: rhs_at(t, y, params, u_grid, spec.step_s), (0.0, t_out[-1]), y0,
                    method="LSODA", rtol=1e-9, atol=atol, t_eval=t_out, max_step=5e-3)
    assert sol.success, sol.message
    return sol.y


@pytest.mark.parametrize("method", ["rkc", "trbdf2", "rk4"])
@pytest.mark.parametrize("configuration", [1, 2])
def test_dynamic_valves_agree_with_lsoda_within_1_percent_rms_velocity(configuration, method):
    solver = {"method": method, **({"step_s": 1e-5} if method == "rk4" else {})}
    spec = dynamic_spec(configuration, signal=REVERSING, solver=solver)
    r = simulate(spec)
    y = _lsoda(spec, r.t)
    assert _rms(r.v - y[L.V]) < 0.01 * _rms(y[L.V])
    assert np.allclose(r.p_A, y[L.P_A], rtol=1e-2, atol=2e4)


@pytest.mark.parametrize("method", ["rkc", "trbdf2"])
@pytest.mark.parametrize("configuration", [1, 2])
def test_hysteretic_valves_agree_with_lsoda_within_1_percent_rms_velocity(configuration, method):
    # Damped well: at damping 0.7 configuration 2's hysteretic CBVs chatter, and the chatter's phase
    # differs by ~1 % RMS velocity between any two accurate methods (LSODA and RK4 at 2.5 us: 0.5 %).
    plain = dynamic_spec(configuration, signal=REVERSING, solver={"method": method}, damping_ratio=2.0)
    # The POCVs reseat 0.3 bar below their 2 bar, the CBVs 7 bar below their 39-47 bar.
    spec = with_values(plain, {f"circuit.{name}.dynamics.hysteresis_pa": 3e4 if name.startswith("pocv") else 7e5
                               for name in _valves(configuration)})
    r = simulate(spec)
    y = _lsoda(spec, r.t)
    assert _rms(r.v - y[L.V]) < 0.01 * _rms(y[L.V])
    assert np.allclose(r.p_A, y[L.P_A], rtol=1e-2, atol=2e4)
    # And hysteresis changes the run: the valves reseat later, so the circuit moves otherwise.
    unhysteretic = simulate(plain)
    assert _rms(r.v - unhysteretic.v) > 1e-3 * _rms(unhysteretic.v)


def test_a_negative_hysteresis_is_refused():
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="hysteresis_pa"):
        dynamic_spec(1, hysteresis_pa=-1.0)


@pytest.mark.parametrize("method", ["rkc", "trbdf2"])
@pytest.mark.parametrize("configuration", [1, 2])
def test_halving_the_step_with_dynamic_valves_changes_rms_velocity_by_less_than_0_5_percent(configuration, method):
    spec = dynamic_spec(configuration, signal={**REVERSING, "hold_s": 1.5}, solver={"method": method})
    coarse = simulate(spec)
    fine = simulate(spec.model_copy(update={"solver": spec.solver.model_copy(update={"step_s": spec.step_s / 2})}))
    assert abs(_rms(coarse.v) / _rms(fine.v) - 1) < 5e-3
    assert abs(coarse.rms_jerk / fine.rms_jerk - 1) < 5e-3


@pytest.mark.parametrize("case", ["pocv_high_load", "pocv_low_load"])
def test_configuration_1s_default_step_with_dynamic_valves_passes_the_convergence_test(case):
    # docs/model.md, "Integration": each default changes RMS velocity by < 0.1 % when its step halves, on
    # the shipped cases (here with the spec's poppets: 100 Hz, damping 0.7, a 2 ms pilot lag).
    from pathlib import Path

    from hydrosize.specs import load_case

    shipped = load_case(Path(__file__).resolve().parents[1] / "configs" / f"{case}.yaml").spec
    spec = with_values(shipped, {f"circuit.{v}.dynamics.model": "second_order" for v in ("pocv_a", "pocv_b")})
    assert spec.method == "trbdf2" and spec.step_s == pytest.approx(2.5e-4)
    coarse = simulate(spec)
    fine = simulate(with_values(spec, {"solver.step_s": spec.step_s / 2}))
    assert abs(_rms(coarse.v) / _rms(fine.v) - 1) < 1e-3
    assert abs(coarse.rms_jerk / fine.rms_jerk - 1) < 1e-3


@pytest.mark.parametrize("hysteresis", [0.0, 3e4])
def test_plain_python_reproduces_the_jitted_run_with_dynamic_valves(tmp_path, hysteresis):
    spec = dynamic_spec(2, 41.0, signal={**STEP, "duration_s": 0.15}, solver={"method": "rkc"},
                        hysteresis_pa=hysteresis)
    jitted = run(spec, "jit")
    plain = run(spec, "python", tmp_path)
    for name in ("x", "v", "p_A", "p_B", "p_a", "p_b"):
        assert np.allclose(getattr(plain, name), getattr(jitted, name), rtol=1e-9, atol=1e-9), name


def test_a_diverged_valve_state_is_named():
    spec = dynamic_spec(1, signal={**STEP, "duration_s": 0.01})
    params = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    names = state_names(params)
    y0[names.index("pocv_b.pilot_pressure")] = 2 * params[L.PRESSURE_LIMIT_HIGH]
    u_grid, n_steps = command_grid(spec.signal, spec.step_s)
    with pytest.raises(SimulationDiverged) as failure:
        run_kernel(params, y0, u_grid, spec.step_s, n_steps, 1, "rkc", 1e-6)
    assert failure.value.state == "pocv_b.pilot_pressure"
    assert "pocv_b.lift" in str(failure.value)


@pytest.mark.parametrize("method", ["rkc", "trbdf2"])
def test_the_closed_loop_carries_dynamic_valves_and_tracks(method):
    from hydrosize.closedloop import run_closed_loop
    from hydrosize.specs import CaseSpec

    spec = dynamic_spec(2)
    data = spec.model_dump(mode="json")
    data.update(solver={"method": method},
                closed_loop={"controller": {"gain": 300, "zeros_rad_s": [10], "integrators": 1}, "workers": 1,
                             "duration_s": 3.0, "loads_kg": [0], "references_m_s": [0.03, -0.03]})
    result = run_closed_loop(CaseSpec.model_validate(data))
    for loop in result.runs:
        assert loop.status == "ok"
        assert abs(loop.metrics["steady_state_error_m_s"]) < 0.02 * 0.03
        assert np.allclose(np.gradient(loop.x, loop.t)[10:-10], loop.v[10:-10], atol=2e-3)


def test_a_dynamic_valve_makes_trbdf2_configuration_1s_default_method():
    assert make_spec(1).method == "rkc" and make_spec(1).step_s == pytest.approx(1e-3)
    spec = dynamic_spec(1)
    assert spec.has_dynamic_valves and spec.method == "trbdf2" and spec.step_s == pytest.approx(2.5e-4)
    assert dynamic_spec(1, solver={"method": "rkc"}).method == "rkc"     # the user's choice stands
    assert dynamic_spec(2).method == "trbdf2"
