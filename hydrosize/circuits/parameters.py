"""From a validated spec to the flat parameter vector and initial state the
kernels take."""
import numpy as np

from hydrosize.circuits import layout as L
from hydrosize.circuits.components import CONTACT_FREQUENCY_RATIO, load_force
from hydrosize.circuits.rhs import circuit_rhs

__all__ = ["LOAD_LAWS", "PRESSURE_LIMIT_HIGH_PA", "PRESSURE_LIMIT_LOW_PA", "VALVE_BLOCKS", "derive_constants",
           "dynamic_valves", "initial_state", "parameter_vector", "state_count", "state_names"]

LOAD_LAWS = {"none": 0, "position_spring": 1, "constant": 2}
# Guard against a diverged run: far beyond any relief setting, and below
# absolute vacuum (the cavitation model keeps real runs above it).
PRESSURE_LIMIT_HIGH_PA = 1.0e8
PRESSURE_LIMIT_LOW_PA = -1.5e5

_CIRCUIT_STATE_NAMES = ("x", "v", "p_A", "p_B", "Q_pump", "p_a", "p_b")
#: The valves that may move, each with its dynamics block in the parameter vector, in state order.
VALVE_BLOCKS = {"pocv_a": L.DYN_POCV_A, "pocv_b": L.DYN_POCV_B, "cbv_a": L.DYN_CBV_A, "cbv_b": L.DYN_CBV_B}


def dynamic_valves(circuit) -> dict:
    """The circuit's valves whose ``dynamics.model`` is not static, name -> valve spec, in state order.

    Parameters
    ----------
    circuit : PocvCircuitSpec or CbvCircuitSpec
        The circuit.
    """
    return {name: getattr(circuit, name) for name in VALVE_BLOCKS
            if hasattr(circuit, name) and getattr(circuit, name).dynamics.model != "static"}


def _valve_states(valve) -> int:
    # Lift and lift rate, then the lagged pilot and the held opening where the spec asks for them.
    dynamics = valve.dynamics
    return 2 + (dynamics.pilot_time_constant_s > 0.0) + (dynamics.hysteresis_pa > 0.0)


def state_count(circuit) -> int:
    """Length of the circuit's state: its own states, then two to four per dynamic valve.

    Parameters
    ----------
    circuit : PocvCircuitSpec or CbvCircuitSpec
        The circuit.
    """
    own = L.N_STATES_CONFIG1 if circuit.configuration == 1 else L.N_STATES_CONFIG2
    return own + sum(_valve_states(valve) for valve in dynamic_valves(circuit).values())


def state_names(p) -> tuple:
    """The names of the states a parameter vector's circuit carries, in order
    (``x``, ``v``, ``p_A``, ... then ``pocv_a.lift``, ``pocv_a.lift_rate``,
    ``pocv_a.pilot_pressure``, ``pocv_a.held_opening`` for each dynamic valve).

    Parameters
    ----------
    p : ndarray
        Parameter vector of :func:`parameter_vector`.
    """
    own = L.N_STATES_CONFIG1 if p[L.CONFIGURATION] == 1 else L.N_STATES_CONFIG2
    names = {i: name for i, name in enumerate(_CIRCUIT_STATE_NAMES[:own])}
    for valve, block in VALVE_BLOCKS.items():
        lift = int(p[block + L.DYN_LIFT_STATE])
        if lift >= 0:
            names[lift] = f"{valve}.lift"
            names[lift + 1] = f"{valve}.lift_rate"
        pilot = int(p[block + L.DYN_PILOT_STATE])
        if pilot >= 0:
            names[pilot] = f"{valve}.pilot_pressure"
        held = int(p[block + L.DYN_PLAY_STATE])
        if held >= 0:
            names[held] = f"{valve}.held_opening"
    return tuple(names[i] for i in range(len(names)))


def parameter_vector(circuit, load) -> np.ndarray:
    """Parameter vector (see :mod:`hydrosize.circuits.layout`) of a circuit and load spec.

    Parameters
    ----------
    circuit : PocvCircuitSpec or CbvCircuitSpec
        The circuit (configuration 1 or 2); configuration 1 counts its line
        volumes into the chambers, configuration 2 fills the CBV blocks.
    load : LoadSpec
        The external load and the attached mass.
    """
    p = np.zeros(L.N_PARAMS)
    act = circuit.actuator
    half = 0.5 * act.stroke_m
    p[L.CONFIGURATION] = circuit.configuration
    p[L.CAP_AREA] = act.cap_area_m2
    p[L.ROD_AREA] = act.rod_side_area_m2
    p[L.STROKE] = act.stroke_m
    # Configuration 1 has no pump-side volume: its lines belong to the chambers.
    line_a = circuit.lines.volume_a_m3 if circuit.configuration == 1 else 0.0
    line_b = circuit.lines.volume_b_m3 if circuit.configuration == 1 else 0.0
    p[L.VOLUME_A_MID] = act.dead_volume_a_m3 + line_a + act.cap_area_m2 * half
    p[L.VOLUME_B_MID] = act.dead_volume_b_m3 + line_b + act.rod_side_area_m2 * half
    p[L.MASS] = act.equivalent_mass_kg + load.attached_mass_kg
    p[L.BULK_MODULUS] = circuit.fluid.bulk_modulus_pa
    p[L.DENSITY] = circuit.fluid.density_kg_m3
    p[L.DISCHARGE_COEFF] = circuit.orifice.discharge_coefficient
    p[L.CHARGE_PRESSURE] = circuit.charge_pressure_pa
    p[L.CAVITATION_PRESSURE] = circuit.fluid.cavitation_pressure_pa
    p[L.CAVITATION_KNEE] = circuit.fluid.cavitation_knee_pa
    p[L.PUMP_GAIN] = circuit.pump.flow_gain_m3_s_per_v
    p[L.PUMP_TAU] = circuit.pump.time_constant_s
    p[L.PUMP_DEAD_BAND] = circuit.pump.input_dead_band_v
    p[L.PUMP_LEAKAGE] = circuit.pump.leakage_m3_s_per_pa
    p[L.PUMP_MAX_FLOW] = circuit.pump.max_flow_m3_s
    p[L.LINE_VISCOUS] = circuit.lines.viscous_coefficient_pa_s_per_m3
    p[L.LINE_DRAG] = circuit.lines.drag_coefficient_pa_s2_per_m6
    p[L.LINE_VOLUME_A] = circuit.lines.volume_a_m3
    p[L.LINE_VOLUME_B] = circuit.lines.volume_b_m3
    fr = circuit.friction
    p[L.FRICTION_VISCOUS] = fr.viscous_n_s_per_m
    p[L.FRICTION_COULOMB_PRESSURE] = fr.coulomb_pressure_coefficient_n_per_pa
    p[L.FRICTION_PRELOAD] = fr.preload_n
    p[L.FRICTION_BREAKAWAY_RATIO] = fr.breakaway_ratio
    p[L.FRICTION_STRIBECK] = fr.stribeck_coefficient_s_per_m
    p[L.FRICTION_REG_VELOCITY] = fr.regularisation_velocity_m_s
    p[L.LOAD_LAW] = LOAD_LAWS[load.law]
    p[L.LOAD_STIFFNESS] = load.position_stiffness_n_per_m
    p[L.LOAD_CENTRE] = load.centre_position_m
    p[L.LOAD_FORCE] = load.force_n
    p[L.END_STOP_STIFFNESS] = circuit.end_stops.stiffness_n_per_m
    p[L.END_STOP_DAMPING] = circuit.end_stops.damping_n_s_per_m
    p[L.ORIFICE_TRANSITION] = circuit.orifice.transition_pressure_pa
    for block, valve in ((L.POCV_A, circuit.pocv_a), (L.POCV_B, circuit.pocv_b)):
        p[block + L.POCV_PILOT] = valve.pilot_ratio
        p[block + L.POCV_CRACK] = valve.cracking_pressure_pa
        p[block + L.POCV_FULL] = valve.full_open_pressure_pa
        p[block + L.POCV_AMAX] = valve.max_area_m2
        p[block + L.POCV_GAIN] = valve.area_gain_m2_per_pa
    if circuit.configuration == 2:
        for block, valve in ((L.CBV_A, circuit.cbv_a), (L.CBV_B, circuit.cbv_b)):
            p[block + L.CBV_PILOT] = valve.pilot_ratio
            p[block + L.CBV_CRACK] = valve.cracking_pressure_pa
            p[block + L.CBV_GAIN] = valve.area_gain_m2_per_pa
            p[block + L.CBV_AMAX] = valve.max_area_m2
            p[block + L.CBV_CHECK_CRACK] = valve.check_cracking_pressure_pa
            p[block + L.CBV_CHECK_GAIN] = valve.check_area_gain_m2_per_pa
            p[block + L.CBV_CHECK_AMAX] = valve.check_max_area_m2
    p[L.RELIEF_SETTING] = circuit.relief.setting_pa
    p[L.RELIEF_OVERRIDE] = circuit.relief.override_pa
    p[L.RELIEF_AMAX] = circuit.relief.max_area_m2
    p[L.PRESSURE_LIMIT_HIGH] = PRESSURE_LIMIT_HIGH_PA
    p[L.PRESSURE_LIMIT_LOW] = PRESSURE_LIMIT_LOW_PA
    # The flow force's geometry without C_d (the right-hand side multiplies by it): 2 cos(theta) / A_seat.
    for index, name in ((L.FLOW_FORCE_POCV_A, "pocv_a"), (L.FLOW_FORCE_POCV_B, "pocv_b"),
                        (L.FLOW_FORCE_CBV_A, "cbv_a"), (L.FLOW_FORCE_CBV_B, "cbv_b")):
        valve = getattr(circuit, name, None)
        if valve is not None:
            p[index] = valve.flow_force.closing_pa_per_m2(1.0)
            if p[index] != 0.0:
                p[L.VALVE_DYNAMICS] = 1.0
    _fill_valve_dynamics(p, circuit)
    return derive_constants(p)


def _fill_valve_dynamics(p, circuit):
    # Static valves: no states. Dynamic ones: their states after the circuit's, in VALVE_BLOCKS order.
    for block in VALVE_BLOCKS.values():
        p[block + L.DYN_LIFT_STATE] = p[block + L.DYN_PILOT_STATE] = p[block + L.DYN_PLAY_STATE] = -1.0
    index = L.N_STATES_CONFIG1 if circuit.configuration == 1 else L.N_STATES_CONFIG2
    for name, valve in dynamic_valves(circuit).items():
        block = VALVE_BLOCKS[name]
        dynamics = valve.dynamics
        p[block + L.DYN_LIFT_STATE] = index
        p[block + L.DYN_OMEGA] = 2.0 * np.pi * dynamics.natural_frequency_hz
        p[block + L.DYN_ZETA] = dynamics.damping_ratio
        index += 2
        if dynamics.pilot_time_constant_s > 0.0:
            p[block + L.DYN_PILOT_STATE] = index
            p[block + L.DYN_INV_PILOT_TAU] = 1.0 / dynamics.pilot_time_constant_s
            index += 1
        if dynamics.hysteresis_pa > 0.0:
            p[block + L.DYN_PLAY_STATE] = index
            p[block + L.DYN_PLAY_WIDTH] = dynamics.hysteresis_pa
            index += 1
        p[L.VALVE_DYNAMICS] = 1.0


def derive_constants(p: np.ndarray) -> np.ndarray:
    """Fill the derived entries of a parameter vector (``layout.SQRT_2_OVER_DENSITY``
    onwards) from its primary entries, in place, and return it.

    :func:`parameter_vector` calls it; call it again after editing a primary
    entry in place, or the right-hand side keeps using the old value.

    Parameters
    ----------
    p : ndarray
        Parameter vector, length ``layout.N_PARAMS``, its primary entries
        filled; modified in place.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.float64
        p[L.SQRT_2_OVER_DENSITY] = np.sqrt(f(2.0) / p[L.DENSITY])
        p[L.ORIFICE_TRANSITION_SQ] = p[L.ORIFICE_TRANSITION] * p[L.ORIFICE_TRANSITION]
        p[L.HALF_STROKE] = 0.5 * p[L.STROKE]
        p[L.INV_PUMP_TAU] = f(1.0) / p[L.PUMP_TAU]
        p[L.INV_MASS] = f(1.0) / p[L.MASS]
        p[L.INV_CAVITATION_KNEE] = f(1.0) / p[L.CAVITATION_KNEE]
        p[L.INV_LINE_VOLUME_A] = f(1.0) / p[L.LINE_VOLUME_A]
        p[L.INV_LINE_VOLUME_B] = f(1.0) / p[L.LINE_VOLUME_B]
    return p


def initial_state(circuit, load, initial) -> np.ndarray:
    """State at rest at ``initial.position_m``.

    With ``pressures='equilibrium'`` the chamber pressures balance the load
    (friction is zero at rest) with the lower of the two at charge
    pressure, so a run starts without a start-up transient; pump-side nodes
    sit at charge pressure.

    Parameters
    ----------
    circuit : PocvCircuitSpec or CbvCircuitSpec
        The circuit; its configuration and its dynamic valves set the
        state's length (:func:`state_count`). A dynamic valve starts at rest
        where its static law would be, its lagged pilot at the pilot pressure.
    load : LoadSpec
        The external load the equilibrium pressures balance.
    initial : InitialSpec
        Start position, m from mid-stroke, and how the chamber pressures
        start (``'equilibrium'`` or ``'charge'``).
    """
    y = np.zeros(state_count(circuit))
    pc = circuit.charge_pressure_pa
    y[L.X] = initial.position_m
    y[L.P_A] = y[L.P_B] = pc
    if circuit.configuration == 2:
        y[L.P_NA] = y[L.P_NB] = pc
    if initial.pressures == "equilibrium":
        a_cap = circuit.actuator.cap_area_m2
        a_rod = circuit.actuator.rod_side_area_m2
        force = load_force(initial.position_m, LOAD_LAWS[load.law],
                           load.position_stiffness_n_per_m,
                           load.centre_position_m, load.force_n)
        if force >= pc * (a_cap - a_rod):
            y[L.P_A] = (force + pc * a_rod) / a_cap
        else:
            y[L.P_B] = (pc * a_cap - force) / a_rod
    if dynamic_valves(circuit):
        _rest_valves(y, circuit, load)
    return y


def _rest_valves(y, circuit, load):
    # At rest the lagged pilot equals the pilot, so each poppet rests where the static law puts it.
    p = parameter_vector(circuit, load)
    static = p.copy()
    for block in VALVE_BLOCKS.values():      # every valve on its static law (a flow force kept)
        static[block + L.DYN_LIFT_STATE] = static[block + L.DYN_PILOT_STATE] = static[block + L.DYN_PLAY_STATE] = -1.0
    aux = np.empty(L.N_AUX)
    circuit_rhs(y, 0.0, static, np.empty(y.shape[0]), aux)
    node_a, node_b = (L.P_NA, L.P_NB) if circuit.configuration == 2 else (L.P_A, L.P_B)
    for name, block in VALVE_BLOCKS.items():
        area, max_area = _AREAS[name]
        lift = int(p[block + L.DYN_LIFT_STATE])
        if lift >= 0:
            y[lift] = aux[area] / p[max_area]
        pilot = int(p[block + L.DYN_PILOT_STATE])
        if pilot >= 0:
            # Cross-piloted: a valve on side a by node b, on side b by node a.
            y[pilot] = y[node_b] if name.endswith("_a") else y[node_a]
    held = [int(p[block + L.DYN_PLAY_STATE]) for block in VALVE_BLOCKS.values()]
    if any(h >= 0 for h in held):
        # A held opening starts at the effective pressure's, as if the forces had risen to it: from
        # far below, the play's rate (linear there) takes it there in one derivative; a second one
        # settles the rounding.
        for h in held:
            if h >= 0:
                y[h] = -1e6
        dydt = np.empty(y.shape[0])
        for _ in range(2):
            circuit_rhs(y, 0.0, p, dydt, aux)
            for block, h in zip(VALVE_BLOCKS.values(), held):
                if h >= 0 and dydt[h] > 0.0:
                    y[h] += dydt[h] / (CONTACT_FREQUENCY_RATIO * p[block + L.DYN_OMEGA])


# Each valve's area output and the parameter of its full-open area.
_AREAS = {"pocv_a": (L.AREA_POCV_A, L.POCV_A + L.POCV_AMAX), "pocv_b": (L.AREA_POCV_B, L.POCV_B + L.POCV_AMAX),
          "cbv_a": (L.AREA_CBV_A_PILOT, L.CBV_A + L.CBV_AMAX), "cbv_b": (L.AREA_CBV_B_PILOT, L.CBV_B + L.CBV_AMAX)}
