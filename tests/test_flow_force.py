"""Flow forces (``circuit.<valve>.flow_force``): the jet's closing force on a poppet.

The static law with it solves its own force balance; unset it is the
thesis's law bit for bit; a stiff fast dynamic poppet converges to the
static law with it; the integrators carry it as accurately as LSODA.
"""
import math

import numpy as np
import pytest
from pydantic import ValidationError

from conftest import make_spec, run
from hydrosize.circuits import layout as L
from hydrosize.circuits.components import (
    clipped_linear_area, clipped_linear_area_against_flow_force, pocv_area, pocv_area_against_flow_force,
)
from hydrosize.circuits.parameters import parameter_vector
from hydrosize.simulation import simulate
from hydrosize.specs.circuit import FlowForceSpec
from hydrosize.specs.params import with_values

from test_valve_dynamics import REVERSING, _lsoda, _rms, _valves, dynamic_spec

# Table 4.2's POCV at its baseline (eq. 3.10 with the constants list's k).
CRACK, FULL, A_MAX, GAIN = 2.0e5, 7.28e5, 0.44e-4, 8.33e-11


def _seated(configuration, seat_area_m2, jet_angle_deg=69.0):
    return {f"circuit.{name}.flow_force.seat_area_m2": seat_area_m2 for name in _valves(configuration)} | {
        f"circuit.{name}.flow_force.jet_angle_deg": jet_angle_deg for name in _valves(configuration)}


# Three of eq. 3.10's shapes: the baseline's ramp that reaches A_max at p_max, a law that jumps up to A_max
# at p_max from part-way up its ramp, and a snap-open law (p_max at or below cracking; Table 5.1 searches both).
LAWS = {"ramp": (CRACK, FULL, A_MAX, GAIN), "jump": (2e5, 4e5, A_MAX, GAIN), "snap": (5e5, 3e5, A_MAX, GAIN)}


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("closing", [0.0, 5e9, 5e10, 2e11])
def test_the_static_area_solves_the_poppets_balance_with_the_jets_force(law, closing):
    # A = law(p_e - c A): the flow force c A is taken off the opening pressure at the opening it makes.
    # Where the law jumps, no area solves it exactly: the poppet rides the jump, the balance held on it.
    crack, full, a_max, gain = LAWS[law]
    jump = max(full, crack)
    for p_e in np.linspace(0.0, 3e6, 601):
        area = pocv_area_against_flow_force(p_e, crack, full, a_max, gain, closing)
        assert 0.0 <= area <= a_max
        balance = p_e - closing * area
        law_area = pocv_area(balance, crack, full, a_max, gain)
        if closing == 0.0:
            assert area == pocv_area(p_e, crack, full, a_max, gain)
            assert clipped_linear_area_against_flow_force(p_e, crack, gain, a_max, 0.0) == clipped_linear_area(
                p_e, crack, gain, a_max)
        elif law_area != pytest.approx(area, rel=1e-9, abs=1e-15):
            # On the jump: the balance sits at it, and the area lies between the law's two sides there.
            assert balance == pytest.approx(jump, rel=1e-9), (p_e, area)
            below = 0.0 if full <= crack else min(gain * (jump - crack), a_max)
            assert below - 1e-15 <= area <= a_max
        cbv = clipped_linear_area_against_flow_force(p_e, crack, gain, a_max, closing)
        if 0.0 < cbv < a_max:
            assert cbv == pytest.approx(gain * (p_e - closing * cbv - crack), rel=1e-12)
        elif cbv == a_max:
            assert clipped_linear_area(p_e - closing * a_max, crack, gain, a_max) == a_max
    # The area never falls as the opening pressure rises.
    areas = [pocv_area_against_flow_force(p_e, crack, full, a_max, gain, closing) for p_e in np.linspace(0, 3e6, 601)]
    assert np.all(np.diff(areas) >= -1e-18)


def test_a_seat_area_is_a_number_field_an_optimisation_can_size():
    from hydrosize.specs.params import number_field

    spec = make_spec(2, 245.0)
    assert spec.circuit.cbv_a.flow_force.seat_area_m2 == 0.0              # 0: none
    assert FlowForceSpec().closing_pa_per_m2(0.61) == 0.0
    assert number_field(spec, "circuit.cbv_a.flow_force.seat_area_m2")


def test_the_jet_force_closes_a_valve_more_the_larger_its_pressure_drop():
    p_e = CRACK + 0.5 * (FULL - CRACK)
    seat = FlowForceSpec(seat_area_m2=A_MAX)
    areas = [pocv_area_against_flow_force(p_e, CRACK, FULL, A_MAX, GAIN, seat.closing_pa_per_m2(0.61) * dp)
             for dp in (0.0, 1e5, 1e6, 1e7)]
    assert areas[0] == pytest.approx(GAIN * (p_e - CRACK))
    assert all(a > b for a, b in zip(areas, areas[1:]))
    # 2 C_d cos(69 deg) k / A_seat = 8.3e-7 1/Pa: at 10 bar the ramp's opening is 1 / 1.83 of the law's.
    assert areas[2] == pytest.approx(areas[0] / (1.0 + 2 * 0.61 * math.cos(math.radians(69.0)) * GAIN / A_MAX * 1e6))
    # A compensated poppet (the jet at right angles to the axis) feels none.
    square = FlowForceSpec(seat_area_m2=A_MAX, jet_angle_deg=89.999999)
    assert square.closing_pa_per_m2(0.61) * 1e7 * A_MAX < 1e-6 * (FULL - CRACK)


@pytest.mark.parametrize("configuration", [1, 2])
def test_no_seat_area_runs_the_static_laws_and_a_vanishing_force_tends_to_them(configuration):
    plain = make_spec(configuration, 245.0, signal=REVERSING)
    p = parameter_vector(plain.circuit, plain.load)
    # No flag and no coefficient: the right-hand side takes the thesis's laws' branch, untouched.
    assert not np.any(p[[L.FLOW_FORCE_POCV_A, L.FLOW_FORCE_POCV_B, L.FLOW_FORCE_CBV_A, L.FLOW_FORCE_CBV_B]])
    assert p[L.VALVE_DYNAMICS] == 0.0
    a = simulate(plain)
    angled = simulate(with_values(plain, {f"circuit.{n}.flow_force.jet_angle_deg": 30.0 for n in _valves(configuration)}))
    assert np.array_equal(a.v, angled.v) and np.array_equal(a.p_A, angled.p_A)
    # The laws with a flow force tend to the thesis's as the force vanishes (a seat of 1e-2 m^2, the
    # bound: a force 450 times smaller than the 22 mm^2 seat's) ...
    faint = simulate(with_values(plain, _seated(configuration, 1e-2)))
    assert _rms(faint.v - a.v) < 1e-4 * _rms(a.v)
    # ... and a strong one changes the run (configuration 2's CBVs throttle tens of bar).
    seated = simulate(with_values(plain, _seated(configuration, 2.2e-5)))
    assert _rms(seated.v - a.v) > 3e-3 * _rms(a.v)
    assert _rms(seated.v - a.v) > 30 * _rms(faint.v - a.v)


@pytest.mark.parametrize("configuration", [1, 2])
def test_a_stiff_fast_poppet_with_flow_force_converges_to_the_static_law_with_it(configuration):
    solver = {"method": "trbdf2", "step_s": 2.5e-4}
    seat = _seated(configuration, 2.2e-5)
    static = simulate(with_values(make_spec(configuration, 245.0, signal=REVERSING, solver=solver), seat))
    errors = []
    for frequency_hz in (50.0, 200.0, 800.0):
        spec = dynamic_spec(configuration, signal=REVERSING, solver=solver, natural_frequency_hz=frequency_hz,
                            damping_ratio=1.0, pilot_time_constant_s=0.0)
        r = simulate(with_values(spec, seat))
        errors.append(_rms(r.v - static.v) / _rms(static.v))
    # The dynamic poppet feels the jet at its own lift, so at rest it sits where the static law puts it.
    assert errors[0] > 2.5 * errors[1] > 6.0 * errors[2]
    assert errors[2] < 5e-3


@pytest.mark.parametrize("model", ["static", "second_order"])
@pytest.mark.parametrize("method", ["rkc", "trbdf2"])
@pytest.mark.parametrize("configuration", [1, 2])
def test_flow_forces_agree_with_lsoda_within_1_percent_rms_velocity(configuration, method, model):
    spec = with_values(dynamic_spec(configuration, signal=REVERSING, solver={"method": method}, damping_ratio=2.0,
                                    model=model), _seated(configuration, 2.2e-5))
    r = simulate(spec)
    y = _lsoda(spec, r.t)
    assert _rms(r.v - y[L.V]) < 0.01 * _rms(y[L.V])
    assert np.allclose(r.p_A, y[L.P_A], rtol=1e-2, atol=2e4)


@pytest.mark.parametrize("field, value", [("seat_area_m2", -1e-5), ("seat_area_m2", 0.1), ("jet_angle_deg", 90.0),
                                          ("jet_angle_deg", -1.0)])
def test_a_seat_area_or_jet_angle_out_of_range_is_refused_by_name(field, value):
    with pytest.raises(ValidationError, match=field):
        make_spec(2, 245.0, circuit={"cbv_a": {"flow_force": {field: value}}})


@pytest.mark.parametrize("model", ["static", "second_order"])
def test_plain_python_reproduces_the_jitted_run_with_flow_forces(tmp_path, model):
    base = dynamic_spec(2, 41.0, signal={"kind": "step", "amplitude_v": 2.0, "start_s": 0.05, "duration_s": 0.15},
                        solver={"method": "rkc"}, model=model)
    spec = with_values(base, _seated(2, 2.2e-5))
    jitted = run(spec, "jit")
    plain = run(spec, "python", tmp_path)
    for name in ("x", "v", "p_A", "p_B", "p_a", "p_b"):
        assert np.allclose(getattr(plain, name), getattr(jitted, name), rtol=1e-9, atol=1e-9), name
