"""Right-hand side of the two circuits (thesis sections 3.1 and 3.2).

One function serves both configurations (a switch on ``p[CONFIGURATION]``)
so the integrator compiles once and numba's cache holds one kernel. Besides
the state derivative it fills ``aux`` with the quantities engineers look at
(acceleration, pump-port pressures, valve areas, ...), so the model is
written once and the outputs can never disagree with the dynamics.

Flow conventions: a POCV or relief flow is positive from its node into the
charge line; the pump delivers ``Q_a`` out of port ``a`` and takes the same
flow in at port ``b``; CBV flows are positive from ``a`` to ``A`` and from
``B`` to ``b``.
"""
from numba import njit

from hydrosize.circuits import layout as L
from hydrosize.circuits.components import (
    CONTACT_FREQUENCY_RATIO, clipped_linear_area, clipped_linear_area_against_flow_force, effective_bulk_modulus,
    end_stop_force, friction_force, held_pressure_rate, line_pressure_drop, load_force, orifice_flow, pocv_area,
    pocv_area_against_flow_force, pocv_effective_pressure, poppet_acceleration, poppet_equilibrium_lift,
    pump_displacement_flow, relief_area,
)

__all__ = ["circuit_rhs"]


@njit(cache=True, inline="always")
def _pocv(p_valve, p_pilot, p, block, pc, cd, s2r, dp_tr_sq):
    """Area and flow (node -> charge) of the POCV whose parameters start at ``block``."""
    pe = pocv_effective_pressure(p_valve, p_pilot, pc, p[block + L.POCV_PILOT])
    area = pocv_area(pe, p[block + L.POCV_CRACK], p[block + L.POCV_FULL],
                     p[block + L.POCV_AMAX], p[block + L.POCV_GAIN])
    flow = orifice_flow(cd, area, p_valve - pc, s2r, dp_tr_sq)
    return area, flow


# Not inlined: only a valve with a flow force calls it, and the static laws' code stays as small as before.
@njit(cache=True)
def _pocv_against_jet(p_valve, p_pilot, p, block, flow_force, pc, cd, s2r, dp_tr_sq):
    """As :func:`_pocv` with the jet's flow force on the poppet (its coefficient at ``flow_force``)."""
    pe = pocv_effective_pressure(p_valve, p_pilot, pc, p[block + L.POCV_PILOT])
    area = pocv_area_against_flow_force(pe, p[block + L.POCV_CRACK], p[block + L.POCV_FULL],
                                        p[block + L.POCV_AMAX], p[block + L.POCV_GAIN],
                                        p[flow_force] * cd * abs(p_valve - pc))
    flow = orifice_flow(cd, area, p_valve - pc, s2r, dp_tr_sq)
    return area, flow


@njit(cache=True, inline="always")
def _jet_closing(y, p, dyn, flow_force, cd, dp, max_area):
    """The flow force on a dynamic poppet as a pressure off its balance, Pa: ``2 C_d cos(theta) A |dp| /
    A_seat`` at its present opening ``A``."""
    if p[flow_force] == 0.0:
        return 0.0
    lift = y[int(p[dyn + L.DYN_LIFT_STATE])]
    return p[flow_force] * cd * abs(dp) * max_area * min(max(lift, 0.0), 1.0)


@njit(cache=True, inline="always")
def _lagged_pilot(y, p, dyn, p_pilot):
    """The pilot pressure a dynamic valve's poppet sees, and its derivative
    (the pressure itself and 0 without a pilot lag)."""
    j = int(p[dyn + L.DYN_PILOT_STATE])
    if j < 0:
        return p_pilot, 0.0
    return y[j], (p_pilot - y[j]) * p[dyn + L.DYN_INV_PILOT_TAU]


@njit(cache=True, inline="always")
def _held(y, p, dyn, p_effective, cracking, gain, max_area):
    """The effective pressure a dynamic valve's law acts on, and the rate of
    its state: with hysteresis the pressure its seal friction holds, else
    ``p_effective`` and 0. The state is that pressure's place on the opening
    ramp, ``(p_h - p_cr) k / A_max`` (0 at cracking, 1 at full stroke), so the
    error control sees it on the scale of the valve's opening, as the lift."""
    h = int(p[dyn + L.DYN_PLAY_STATE])
    if h < 0:
        return p_effective, 0.0
    ramp = max_area / gain
    held = cracking + y[h] * ramp
    # The play relaxes as fast as the seat contact acts: rate-independent on the poppet's time scale.
    rate = CONTACT_FREQUENCY_RATIO * p[dyn + L.DYN_OMEGA]
    return held, held_pressure_rate(p_effective, held, p[dyn + L.DYN_PLAY_WIDTH], rate) / ramp


@njit(cache=True, inline="always")
def _poppet(y, p, dyn, static_area, p_effective, cracking, gain, max_area):
    """Area, lift rate and lift acceleration of a dynamic valve's poppet."""
    i = int(p[dyn + L.DYN_LIFT_STATE])
    lift = y[i]
    rate = y[i + 1]
    balance = poppet_equilibrium_lift(static_area, p_effective, cracking, gain, max_area)
    acceleration = poppet_acceleration(lift, rate, balance, p[dyn + L.DYN_OMEGA], p[dyn + L.DYN_ZETA])
    return max_area * min(max(lift, 0.0), 1.0), rate, acceleration


@njit(cache=True, inline="always")
def _pocv_dynamic(y, p_valve, p_pilot, p, block, dyn, flow_force, pc, cd, s2r, dp_tr_sq):
    """Area, flow, lift rate, lift acceleration, pilot-lag derivative and
    held-opening rate of a dynamic POCV."""
    pilot, d_pilot = _lagged_pilot(y, p, dyn, p_pilot)
    balance = (pocv_effective_pressure(p_valve, pilot, pc, p[block + L.POCV_PILOT])
               - _jet_closing(y, p, dyn, flow_force, cd, p_valve - pc, p[block + L.POCV_AMAX]))
    pe, d_held = _held(y, p, dyn, balance, p[block + L.POCV_CRACK], p[block + L.POCV_GAIN], p[block + L.POCV_AMAX])
    static = pocv_area(pe, p[block + L.POCV_CRACK], p[block + L.POCV_FULL],
                       p[block + L.POCV_AMAX], p[block + L.POCV_GAIN])
    area, rate, acceleration = _poppet(y, p, dyn, static, pe, p[block + L.POCV_CRACK], p[block + L.POCV_GAIN],
                                       p[block + L.POCV_AMAX])
    flow = orifice_flow(cd, area, p_valve - pc, s2r, dp_tr_sq)
    return area, flow, rate, acceleration, d_pilot, d_held


@njit(cache=True, inline="always")
def _store_valve(dydt, p, dyn, rate, acceleration, d_pilot, d_held):
    """Write a dynamic valve's state derivatives (nothing for a static valve)."""
    i = int(p[dyn + L.DYN_LIFT_STATE])
    if i < 0:
        return
    dydt[i] = rate
    dydt[i + 1] = acceleration
    j = int(p[dyn + L.DYN_PILOT_STATE])
    if j >= 0:
        dydt[j] = d_pilot
    h = int(p[dyn + L.DYN_PLAY_STATE])
    if h >= 0:
        dydt[h] = d_held


@njit(cache=True, inline="always")
def _relief(p_node, p, pc, cd, s2r, dp_tr_sq):
    """Area and flow (node -> charge) of a pressure-relief valve."""
    area = relief_area(p_node, p[L.RELIEF_SETTING], p[L.RELIEF_OVERRIDE], p[L.RELIEF_AMAX])
    flow = orifice_flow(cd, area, p_node - pc, s2r, dp_tr_sq)
    return area, flow


@njit(cache=True, inline="always")
def _cbv_areas(p_load, p_pilot, p_check_dp, p, block):
    """Pilot-assisted throttling area (A_3/A_4, eqs. 3.19-3.21) and check
    area (A_5/A_6, eq. 3.22) of one counterbalance valve."""
    pe = p[block + L.CBV_PILOT] * p_pilot + p_load
    pilot_area = clipped_linear_area(pe, p[block + L.CBV_CRACK], p[block + L.CBV_GAIN],
                                     p[block + L.CBV_AMAX])
    check_area = clipped_linear_area(p_check_dp, p[block + L.CBV_CHECK_CRACK],
                                     p[block + L.CBV_CHECK_GAIN], p[block + L.CBV_CHECK_AMAX])
    return pilot_area, check_area


# Not inlined: only a valve with a flow force calls it, and the static laws' code stays as small as before.
@njit(cache=True)
def _cbv_areas_against_jet(p_load, p_pilot, p_check_dp, p, block, flow_force, cd):
    """As :func:`_cbv_areas` with the jet's flow force on the main poppet (``p_check_dp``, the drop
    from the pump side to the actuator, is the drop across it)."""
    pe = p[block + L.CBV_PILOT] * p_pilot + p_load
    pilot_area = clipped_linear_area_against_flow_force(pe, p[block + L.CBV_CRACK], p[block + L.CBV_GAIN],
                                                        p[block + L.CBV_AMAX], p[flow_force] * cd * abs(p_check_dp))
    check_area = clipped_linear_area(p_check_dp, p[block + L.CBV_CHECK_CRACK],
                                     p[block + L.CBV_CHECK_GAIN], p[block + L.CBV_CHECK_AMAX])
    return pilot_area, check_area


@njit(cache=True, inline="always")
def _cbv_areas_dynamic(y, p_load, p_pilot, p_check_dp, p, block, dyn, flow_force, cd):
    """As :func:`_cbv_areas` with the main poppet dynamic: its area, the check
    area, the poppet's lift rate and acceleration, the pilot-lag derivative
    and the held-opening rate."""
    pilot, d_pilot = _lagged_pilot(y, p, dyn, p_pilot)
    balance = (p[block + L.CBV_PILOT] * pilot + p_load
               - _jet_closing(y, p, dyn, flow_force, cd, p_check_dp, p[block + L.CBV_AMAX]))
    pe, d_held = _held(y, p, dyn, balance, p[block + L.CBV_CRACK], p[block + L.CBV_GAIN], p[block + L.CBV_AMAX])
    static = clipped_linear_area(pe, p[block + L.CBV_CRACK], p[block + L.CBV_GAIN], p[block + L.CBV_AMAX])
    pilot_area, rate, acceleration = _poppet(y, p, dyn, static, pe, p[block + L.CBV_CRACK], p[block + L.CBV_GAIN],
                                             p[block + L.CBV_AMAX])
    check_area = clipped_linear_area(p_check_dp, p[block + L.CBV_CHECK_CRACK],
                                     p[block + L.CBV_CHECK_GAIN], p[block + L.CBV_CHECK_AMAX])
    return pilot_area, check_area, rate, acceleration, d_pilot, d_held


@njit(cache=True)
def circuit_rhs(y, u_v, p, dydt, aux, with_aux=True):
    """Time derivative of the circuit state.

    Parameters
    ----------
    y : ndarray
        State (see :mod:`hydrosize.circuits.layout`), SI units.
    u_v : float
        Pump command, V.
    p : ndarray
        Parameter vector built by :func:`hydrosize.circuits.parameters.parameter_vector`
        (its derived constants up to date: ``parameters.derive_constants``).
    dydt : ndarray
        Output: the state derivative, same length as ``y``.
    aux : ndarray
        Output: auxiliary quantities, length ``layout.N_AUX``.
    with_aux : bool
        Fill ``aux``. The integrators pass False inside their steps (about a
        fifth of the cost) and True only at recorded samples.

    All outputs are written at the end: numba cannot tell ``dydt`` and
    ``aux`` from ``y`` and ``p``, so an earlier store would make it reload
    every parameter read after it.
    """
    x = y[L.X]
    v = y[L.V]
    p_cap = y[L.P_A]
    p_rod = y[L.P_B]
    q_pump = y[L.Q_PUMP]
    config2 = p[L.CONFIGURATION] == 2.0
    cd = p[L.DISCHARGE_COEFF]
    s2r = p[L.SQRT_2_OVER_DENSITY]
    dp_tr_sq = p[L.ORIFICE_TRANSITION_SQ]
    pc = p[L.CHARGE_PRESSURE]
    a_cap = p[L.CAP_AREA]
    a_rod = p[L.ROD_AREA]

    # Pump (eq. 6.7 lag, its displacement limited) with cross-port leakage between its two nodes.
    if config2:
        p_node_a = y[L.P_NA]
        p_node_b = y[L.P_NB]
    else:
        p_node_a = p_cap
        p_node_b = p_rod
    q_command = pump_displacement_flow(u_v, p[L.PUMP_GAIN], p[L.PUMP_DEAD_BAND], p[L.PUMP_MAX_FLOW])
    dq_pump = (q_command - q_pump) * p[L.INV_PUMP_TAU]
    q_port = q_pump - p[L.PUMP_LEAKAGE] * (p_node_a - p_node_b)

    # POCVs and relief valves sit on the pump-side nodes, piloted crosswise.
    # A dynamic valve's poppet has states of its own; a static one feeling a
    # flow force has its own law; the thesis's static law (the default) has
    # neither, and its arithmetic is the same as without the options. One test
    # (``dynamic``) guards both, so the thesis's laws run the code they ran.
    dynamic = p[L.VALVE_DYNAMICS] != 0.0
    rate_pocv_a = acc_pocv_a = dpilot_pocv_a = held_pocv_a = 0.0
    rate_pocv_b = acc_pocv_b = dpilot_pocv_b = held_pocv_b = 0.0
    rate_cbv_a = acc_cbv_a = dpilot_cbv_a = held_cbv_a = 0.0
    rate_cbv_b = acc_cbv_b = dpilot_cbv_b = held_cbv_b = 0.0
    if dynamic and p[L.DYN_POCV_A + L.DYN_LIFT_STATE] >= 0.0:
        area_pocv_a, q_pocv_a, rate_pocv_a, acc_pocv_a, dpilot_pocv_a, held_pocv_a = _pocv_dynamic(
            y, p_node_a, p_node_b, p, L.POCV_A, L.DYN_POCV_A, L.FLOW_FORCE_POCV_A, pc, cd, s2r, dp_tr_sq)
    elif dynamic and p[L.FLOW_FORCE_POCV_A] != 0.0:
        area_pocv_a, q_pocv_a = _pocv_against_jet(p_node_a, p_node_b, p, L.POCV_A, L.FLOW_FORCE_POCV_A, pc, cd, s2r,
                                                  dp_tr_sq)
    else:
        area_pocv_a, q_pocv_a = _pocv(p_node_a, p_node_b, p, L.POCV_A, pc, cd, s2r, dp_tr_sq)
    if dynamic and p[L.DYN_POCV_B + L.DYN_LIFT_STATE] >= 0.0:
        area_pocv_b, q_pocv_b, rate_pocv_b, acc_pocv_b, dpilot_pocv_b, held_pocv_b = _pocv_dynamic(
            y, p_node_b, p_node_a, p, L.POCV_B, L.DYN_POCV_B, L.FLOW_FORCE_POCV_B, pc, cd, s2r, dp_tr_sq)
    elif dynamic and p[L.FLOW_FORCE_POCV_B] != 0.0:
        area_pocv_b, q_pocv_b = _pocv_against_jet(p_node_b, p_node_a, p, L.POCV_B, L.FLOW_FORCE_POCV_B, pc, cd, s2r,
                                                  dp_tr_sq)
    else:
        area_pocv_b, q_pocv_b = _pocv(p_node_b, p_node_a, p, L.POCV_B, pc, cd, s2r, dp_tr_sq)
    area_rv_a, q_rv_a = _relief(p_node_a, p, pc, cd, s2r, dp_tr_sq)
    area_rv_b, q_rv_b = _relief(p_node_b, p, pc, cd, s2r, dp_tr_sq)

    # Chamber volumes change with position (eqs. 3.4a-b).
    k_oil = p[L.BULK_MODULUS]
    p_cav = p[L.CAVITATION_PRESSURE]
    inv_knee = p[L.INV_CAVITATION_KNEE]
    volume_cap = p[L.VOLUME_A_MID] + a_cap * x
    volume_rod = p[L.VOLUME_B_MID] - a_rod * x
    k_cap = effective_bulk_modulus(p_cap, k_oil, p_cav, inv_knee)
    k_rod = effective_bulk_modulus(p_rod, k_oil, p_cav, inv_knee)

    if config2:
        # CBVs between the pump-side lines and the actuator (eqs. 3.13-3.24).
        if dynamic and p[L.DYN_CBV_A + L.DYN_LIFT_STATE] >= 0.0:
            a3, a5, rate_cbv_a, acc_cbv_a, dpilot_cbv_a, held_cbv_a = _cbv_areas_dynamic(
                y, p_cap, p_node_b, p_node_a - p_cap, p, L.CBV_A, L.DYN_CBV_A, L.FLOW_FORCE_CBV_A, cd)
        elif dynamic and p[L.FLOW_FORCE_CBV_A] != 0.0:
            a3, a5 = _cbv_areas_against_jet(p_cap, p_node_b, p_node_a - p_cap, p, L.CBV_A, L.FLOW_FORCE_CBV_A, cd)
        else:
            a3, a5 = _cbv_areas(p_cap, p_node_b, p_node_a - p_cap, p, L.CBV_A)
        if dynamic and p[L.DYN_CBV_B + L.DYN_LIFT_STATE] >= 0.0:
            a4, a6, rate_cbv_b, acc_cbv_b, dpilot_cbv_b, held_cbv_b = _cbv_areas_dynamic(
                y, p_rod, p_node_a, p_node_b - p_rod, p, L.CBV_B, L.DYN_CBV_B, L.FLOW_FORCE_CBV_B, cd)
        elif dynamic and p[L.FLOW_FORCE_CBV_B] != 0.0:
            a4, a6 = _cbv_areas_against_jet(p_rod, p_node_a, p_node_b - p_rod, p, L.CBV_B, L.FLOW_FORCE_CBV_B, cd)
        else:
            a4, a6 = _cbv_areas(p_rod, p_node_a, p_node_b - p_rod, p, L.CBV_B)
        q_cbv_a = orifice_flow(cd, a3 + a5, p_node_a - p_cap, s2r, dp_tr_sq)
        q_cbv_b = orifice_flow(cd, a4 + a6, p_rod - p_node_b, s2r, dp_tr_sq)
        dp_cap = k_cap / volume_cap * (q_cbv_a - a_cap * v)
        dp_rod = k_rod / volume_rod * (-q_cbv_b + a_rod * v)
        k_na = effective_bulk_modulus(p_node_a, k_oil, p_cav, inv_knee)
        k_nb = effective_bulk_modulus(p_node_b, k_oil, p_cav, inv_knee)
        dp_na = k_na * p[L.INV_LINE_VOLUME_A] * (q_port - q_pocv_a - q_rv_a - q_cbv_a)
        dp_nb = k_nb * p[L.INV_LINE_VOLUME_B] * (-q_port - q_pocv_b - q_rv_b + q_cbv_b)
    else:
        a3 = a4 = a5 = a6 = 0.0
        dp_cap = k_cap / volume_cap * (q_port - q_pocv_a - q_rv_a - a_cap * v)
        dp_rod = k_rod / volume_rod * (-q_port - q_pocv_b - q_rv_b + a_rod * v)
        dp_na = dp_nb = 0.0

    # Piston and load (eq. 3.1).
    hydraulic = p_cap * a_cap - p_rod * a_rod
    friction = friction_force(v, p_cap, p_rod, p[L.FRICTION_VISCOUS],
                              p[L.FRICTION_COULOMB_PRESSURE], p[L.FRICTION_PRELOAD],
                              p[L.FRICTION_BREAKAWAY_RATIO], p[L.FRICTION_STRIBECK],
                              p[L.FRICTION_REG_VELOCITY])
    load = load_force(x, p[L.LOAD_LAW], p[L.LOAD_STIFFNESS], p[L.LOAD_CENTRE], p[L.LOAD_FORCE]) + p[L.EXTERNAL_FORCE]
    stop = end_stop_force(x, v, p[L.HALF_STROKE], p[L.END_STOP_STIFFNESS], p[L.END_STOP_DAMPING])
    acceleration = (hydraulic - friction - load + stop) * p[L.INV_MASS]
    if with_aux:
        # Pump-port pressures: the node plus the line loss of the pump flow.
        dp_line = line_pressure_drop(q_port, p[L.LINE_VISCOUS], p[L.LINE_DRAG])

    dydt[L.X] = v
    dydt[L.V] = acceleration
    dydt[L.P_A] = dp_cap
    dydt[L.P_B] = dp_rod
    dydt[L.Q_PUMP] = dq_pump
    if config2:
        dydt[L.P_NA] = dp_na
        dydt[L.P_NB] = dp_nb
    if dynamic:
        _store_valve(dydt, p, L.DYN_POCV_A, rate_pocv_a, acc_pocv_a, dpilot_pocv_a, held_pocv_a)
        _store_valve(dydt, p, L.DYN_POCV_B, rate_pocv_b, acc_pocv_b, dpilot_pocv_b, held_pocv_b)
        _store_valve(dydt, p, L.DYN_CBV_A, rate_cbv_a, acc_cbv_a, dpilot_cbv_a, held_cbv_a)
        _store_valve(dydt, p, L.DYN_CBV_B, rate_cbv_b, acc_cbv_b, dpilot_cbv_b, held_cbv_b)
    if not with_aux:
        return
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


# The same function inlined into the integrators' stage loops (numba's IR
# inlining: no call, no reference counting of its array arguments).
# With NUMBA_DISABLE_JIT=1 ``circuit_rhs`` is the plain function.
circuit_rhs_inlined = njit(cache=True, inline="always")(getattr(circuit_rhs, "py_func", circuit_rhs))
