"""Physical properties of the nonlinear circuits (thesis chapters 3-4)."""
import numpy as np
import pytest

from conftest import make_spec, run
from hydrosize.simulation import simulate


def _compression_flow(spec, r, side):
    """Flow that compresses the oil on the pump's delivery ``side`` ('A' extending, 'B'
    retracting), m^3/s: ``V/K dp/dt`` over the chamber and, in configuration 2, the
    pump-side node (configuration 1's line volume belongs to its chamber)."""
    c = spec.circuit
    a, dead, line = ((c.actuator.cap_area_m2, c.actuator.dead_volume_a_m3, c.lines.volume_a_m3) if side == "A"
                     else (c.actuator.rod_side_area_m2, c.actuator.dead_volume_b_m3, c.lines.volume_b_m3))
    stroke = a * (0.5 * c.actuator.stroke_m + (r.x if side == "A" else -r.x))
    chamber = r.p_A if side == "A" else r.p_B
    node = r.p_a if side == "A" else r.p_b
    k = c.fluid.bulk_modulus_pa
    if c.configuration == 1:
        return (dead + line + stroke) / k * np.gradient(chamber, r.t)
    return (dead + stroke) / k * np.gradient(chamber, r.t) + line / k * np.gradient(node, r.t)


@pytest.mark.parametrize("configuration", [1, 2])
def test_steady_extension_velocity_is_pump_flow_over_cap_area(configuration):
    # Mass balance at a constant command, once the pump's lag has settled (five time
    # constants): the port flow, k_pmp u less the cross-port leakage C_leak (p_a - p_b),
    # fills A_a v and compresses the oil as the load pressure rises (V/K dp/dt).
    spec = make_spec(configuration, 245.0,
                     signal={"kind": "step", "amplitude_v": 2.0, "start_s": 0.05, "duration_s": 2.8})
    r = simulate(spec)
    a_cap = spec.circuit.actuator.cap_area_m2
    pump = spec.circuit.pump
    steady = r.t > 2.3
    assert 0.05 + 7 * pump.time_constant_s < 2.3  # the lag's residue below 0.1 %
    port = pump.flow_gain_m3_s_per_v * 2.0 - pump.leakage_m3_s_per_pa * (r.p_a - r.p_b)
    assert np.allclose(r.Q_pump[steady], port[steady], rtol=1e-3)
    compression = _compression_flow(spec, r, "A")
    assert np.allclose(a_cap * r.v[steady] + compression[steady], r.Q_pump[steady], rtol=1e-3)
    # The speed is the pump's flow over the cap area, less a few per cent.
    assert np.all(np.abs(r.v[steady] * a_cap / (pump.flow_gain_m3_s_per_v * 2.0) - 1) < 0.05)


@pytest.mark.parametrize("configuration", [1, 2])
def test_steady_retraction_velocity_is_pump_flow_over_rod_area(configuration):
    spec = make_spec(configuration, 245.0,
                     signal={"kind": "step", "amplitude_v": -2.0, "start_s": 0.05, "duration_s": 2.8})
    r = simulate(spec)
    a_rod = spec.circuit.actuator.rod_side_area_m2
    pump = spec.circuit.pump
    steady = r.t > 2.3
    port = -pump.flow_gain_m3_s_per_v * 2.0 - pump.leakage_m3_s_per_pa * (r.p_a - r.p_b)
    assert np.allclose(r.Q_pump[steady], port[steady], rtol=1e-3)
    # The port flow into the rod side fills A_b v and compresses the oil there.
    compression = _compression_flow(spec, r, "B")
    assert np.allclose(a_rod * r.v[steady] - compression[steady], r.Q_pump[steady], rtol=1e-3)
    assert np.all(np.abs(r.v[steady] * a_rod / (-pump.flow_gain_m3_s_per_v * 2.0) - 1) < 0.05)


def test_differential_flow_comes_from_and_returns_to_charge():
    # Extending draws (A_a - A_b) v from the charge circuit; retracting returns it.
    spec = make_spec(1, 245.0, signal={"kind": "square", "amplitude_v": 2.0, "period_s": 6.0,
                                       "start_s": 0.05, "duration_s": 6.05})
    r = simulate(spec)
    a_diff = spec.circuit.actuator.cap_area_m2 - spec.circuit.actuator.rod_side_area_m2
    # Quadrant 1 (pump drives against the load) and quadrant 4 (the load
    # drives, the pump meters the cap side): means over steady windows.
    for window in ((1.5, 2.0), (4.3, 4.8)):
        inside = (r.t > window[0]) & (r.t < window[1])
        assert np.mean(r.Q_charge[inside]) == pytest.approx(a_diff * np.mean(r.v[inside]), rel=0.03)


def test_configuration_1_drifts_to_extension_at_zero_load_and_command():
    # Bias force p_c (A_a - A_b) > friction: the unloaded POCV circuit creeps
    # out (sections 6.4 and 6.8).
    spec = make_spec(1, 0.0, signal={"kind": "step", "amplitude_v": 0.0, "duration_s": 5.0})
    r = simulate(spec)
    assert r.x[-1] - r.x[0] > 1e-4
    assert np.all(np.diff(r.x[r.t > 0.5]) >= 0)


def test_configuration_2_holds_position_at_zero_command():
    # The counterbalance valves stay shut: no drift (section 6.7).
    for mass in (0.0, 245.0):
        spec = make_spec(2, mass, signal={"kind": "step", "amplitude_v": 0.0, "duration_s": 5.0},
                         initial={"position_m": 0.1})
        r = simulate(spec)
        assert np.max(np.abs(r.x - 0.1)) < 1e-5, mass


@pytest.mark.parametrize("configuration", [1, 2])
def test_slow_swing_visits_quadrants_1_4_3_2(configuration):
    # Out from the centre, back through it, and back again (section 4).
    spec = make_spec(configuration, 245.0,
                     signal={"kind": "multistep", "amplitude_v": 1.5, "levels": [0, 1, 0, -1, 0, 1, 0],
                             "hold_s": 2.0, "ramp_s": 0.5})
    r = simulate(spec)
    moving = r.quadrant[r.quadrant > 0]
    order = [int(moving[0])] + [int(q) for prev, q in zip(moving[:-1], moving[1:]) if q != prev]
    # Ignore blips shorter than 50 ms (valve transients at reversal).
    runs, start = [], 0
    for i in range(1, len(moving) + 1):
        if i == len(moving) or moving[i] != moving[start]:
            if i - start >= 50:
                runs.append(int(moving[start]))
            start = i
    collapsed = [q for k, q in enumerate(runs) if k == 0 or q != runs[k - 1]]
    assert collapsed[:4] == [1, 4, 3, 2], (collapsed, order[:12])


@pytest.mark.parametrize("configuration", [1, 2])
@pytest.mark.parametrize("volts", [10.0, -10.0])
def test_piston_never_leaves_the_stroke(configuration, volts):
    # Full command into the end stop: the stop holds the piston (its
    # contact compliance lets it in by less than 0.5 mm at impact) and the
    # relief valves cap the pressure.
    spec = make_spec(configuration, 368.0,
                     signal={"kind": "step", "amplitude_v": volts, "start_s": 0.0, "duration_s": 6.0})
    r = simulate(spec)
    half = 0.5 * spec.circuit.actuator.stroke_m
    assert np.max(np.abs(r.x)) < half + 5e-4
    assert np.max(np.abs(r.x)) > half - 1e-3          # it did reach the stop
    limit = spec.circuit.relief.setting_pa + spec.circuit.relief.override_pa
    assert max(r.p_A.max(), r.p_B.max()) < limit
