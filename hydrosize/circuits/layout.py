"""Index layout of the state, parameter and auxiliary-output vectors.

The jitted kernels take flat float64 arrays (numba compiles module-level
integer constants into the code, so named indices cost nothing). Everything
is SI: m, m/s, Pa, m^3/s, kg, N.
"""

__all__ = ["ACCELERATION", "AREA_CBV_A_CHECK", "AREA_CBV_A_PILOT", "AREA_CBV_B_CHECK", "AREA_CBV_B_PILOT",
           "AREA_POCV_A", "AREA_POCV_B", "AREA_RELIEF_A", "AREA_RELIEF_B", "BULK_MODULUS", "CAP_AREA",
           "CAVITATION_KNEE", "CAVITATION_PRESSURE", "CBV_A", "CBV_AMAX", "CBV_B", "CBV_CHECK_AMAX", "CBV_CHECK_CRACK",
           "CBV_CHECK_GAIN", "CBV_CRACK", "CBV_GAIN", "CBV_PILOT", "CHARGE_PRESSURE", "CONFIGURATION", "DENSITY",
           "DISCHARGE_COEFF", "DYN_BLOCKS", "DYN_CBV_A", "DYN_CBV_B", "DYN_INV_PILOT_TAU", "DYN_LIFT_STATE",
           "DYN_OMEGA", "DYN_PILOT_STATE", "DYN_PLAY_STATE", "DYN_PLAY_WIDTH", "DYN_POCV_A", "DYN_POCV_B", "DYN_ZETA",
           "END_STOP_DAMPING", "END_STOP_STIFFNESS", "EXTERNAL_FORCE", "FRICTION", "FRICTION_BREAKAWAY_RATIO",
           "FRICTION_COULOMB_PRESSURE", "FRICTION_PRELOAD", "FRICTION_REG_VELOCITY", "FRICTION_STRIBECK",
           "FLOW_FORCE_CBV_A", "FLOW_FORCE_CBV_B", "FLOW_FORCE_POCV_A", "FLOW_FORCE_POCV_B",
           "FRICTION_VISCOUS", "HALF_STROKE", "HYDRAULIC_FORCE", "INV_CAVITATION_KNEE", "INV_LINE_VOLUME_A",
           "INV_LINE_VOLUME_B", "INV_MASS", "INV_PUMP_TAU", "LINE_DRAG", "LINE_VISCOUS", "LINE_VOLUME_A",
           "LINE_VOLUME_B", "LOAD", "LOAD_CENTRE", "LOAD_FORCE", "LOAD_LAW", "LOAD_STIFFNESS", "MASS", "N_AUX",
           "N_PARAMS", "N_STATES_CONFIG1", "N_STATES_CONFIG2", "ORIFICE_TRANSITION", "ORIFICE_TRANSITION_SQ", "POCV_A",
           "POCV_AMAX", "POCV_B", "POCV_CRACK", "POCV_FULL", "POCV_GAIN", "POCV_PILOT", "PRESSURE_LIMIT_HIGH",
           "PRESSURE_LIMIT_LOW", "PUMP_DEAD_BAND", "PUMP_GAIN", "PUMP_LEAKAGE", "PUMP_MAX_FLOW", "PUMP_TAU", "P_A",
           "P_B", "P_NA", "P_NB", "P_PORT_A", "P_PORT_B", "Q_CHARGE", "Q_PORT_A", "Q_PUMP", "RELIEF_AMAX",
           "RELIEF_OVERRIDE", "RELIEF_SETTING", "ROD_AREA", "SQRT_2_OVER_DENSITY", "STROKE", "V", "VALVE_DYNAMICS",
           "VOLUME_A_MID", "VOLUME_B_MID", "X"]

# --- state vector -----------------------------------------------------------
# Configuration 1 uses the first five entries, configuration 2 all seven.
X = 0        # piston position from mid-stroke, m (positive = extension)
V = 1        # piston velocity, m/s
P_A = 2      # cap-side chamber pressure, Pa (gauge)
P_B = 3      # rod-side chamber pressure, Pa (gauge)
Q_PUMP = 4   # pump displacement flow behind its first-order lag, m^3/s
P_NA = 5     # configuration 2: pump-side line node 'a' (volume V_03), Pa
P_NB = 6     # configuration 2: pump-side line node 'b' (volume V_04), Pa
N_STATES_CONFIG1 = 5
N_STATES_CONFIG2 = 7
# Then the states of dynamic valves, if any (see DYN_POCV_A below).

# --- parameter vector ---------------------------------------------------------
CONFIGURATION = 0
CAP_AREA = 1
ROD_AREA = 2
STROKE = 3
VOLUME_A_MID = 4          # cap-side volume at mid-stroke (V_01), m^3
VOLUME_B_MID = 5          # rod-side volume at mid-stroke (V_02), m^3
MASS = 6                  # moving mass m = M_eq + M, kg
BULK_MODULUS = 7
DENSITY = 8
DISCHARGE_COEFF = 9
CHARGE_PRESSURE = 10
CAVITATION_PRESSURE = 11  # below this the oil's stiffness falls off, Pa
CAVITATION_KNEE = 12      # width of that fall-off, Pa
PUMP_GAIN = 13
PUMP_TAU = 14
PUMP_DEAD_BAND = 15
PUMP_LEAKAGE = 16
LINE_VISCOUS = 17         # C_Tv, Pa s/m^3
LINE_DRAG = 18            # C_Tl, Pa s^2/m^6
LINE_VOLUME_A = 19        # V_03, configuration 2
LINE_VOLUME_B = 20        # V_04, configuration 2
FRICTION_VISCOUS = 21
FRICTION_COULOMB_PRESSURE = 22
FRICTION_PRELOAD = 23
FRICTION_BREAKAWAY_RATIO = 24
FRICTION_STRIBECK = 25
FRICTION_REG_VELOCITY = 26
LOAD_LAW = 27             # 0 none, 1 position spring, 2 constant force
LOAD_STIFFNESS = 28       # c_m * M, N/m
LOAD_CENTRE = 29          # x_c, m
LOAD_FORCE = 30           # constant load, N
END_STOP_STIFFNESS = 31
END_STOP_DAMPING = 32
ORIFICE_TRANSITION = 33   # laminar/turbulent transition pressure, Pa
# POCV blocks: pilot ratio, cracking, full-open pressure, max area, area gain
POCV_A = 34
POCV_B = 39
POCV_PILOT, POCV_CRACK, POCV_FULL, POCV_AMAX, POCV_GAIN = 0, 1, 2, 3, 4
# CBV blocks: pilot ratio, cracking, area gain, max area, check cracking,
# check area gain, check max area
CBV_A = 44
CBV_B = 51
(CBV_PILOT, CBV_CRACK, CBV_GAIN, CBV_AMAX,
 CBV_CHECK_CRACK, CBV_CHECK_GAIN, CBV_CHECK_AMAX) = 0, 1, 2, 3, 4, 5, 6
RELIEF_SETTING = 58
RELIEF_OVERRIDE = 59
RELIEF_AMAX = 60
PRESSURE_LIMIT_HIGH = 61  # divergence guard, Pa
PRESSURE_LIMIT_LOW = 62
PUMP_MAX_FLOW = 63        # displacement limit D*omega, m^3/s (inf: none)
# Derived constants, filled by parameters.derive_constants from the entries
# above (call it again after editing any of those in place): they move
# divisions and square roots out of the right-hand side.
SQRT_2_OVER_DENSITY = 64     # sqrt(2 / rho), m^1.5/kg^0.5
ORIFICE_TRANSITION_SQ = 65   # dp_tr^2, Pa^2
HALF_STROKE = 66             # stroke / 2, m
INV_PUMP_TAU = 67            # 1 / tau_p, 1/s
INV_MASS = 68                # 1 / m, 1/kg
INV_CAVITATION_KNEE = 69     # 1 / knee, 1/Pa
INV_LINE_VOLUME_A = 70       # 1 / V_03, 1/m^3
INV_LINE_VOLUME_B = 71       # 1 / V_04, 1/m^3
# Valve dynamics (docs/model.md, "Valve dynamics"): one block per valve with a
# poppet that may move (the POCVs, the CBVs' main poppets). A static valve
# (the default) has LIFT_STATE = -1 and carries no state. A dynamic one
# carries its lift (fraction of full stroke, -) and lift rate (1/s) at
# LIFT_STATE and LIFT_STATE + 1, and, with a pilot lag, the lagged pilot
# pressure (Pa) at PILOT_STATE; its states follow the circuit's own
# (N_STATES_CONFIG1 or N_STATES_CONFIG2 of them), in block order. With
# hysteresis it carries, at PLAY_STATE, the opening its seal friction holds it at
# (a play PLAY_WIDTH Pa wide on its effective pressure; rhs._held).
DYN_POCV_A = 72
DYN_POCV_B = 79
DYN_CBV_A = 86
DYN_CBV_B = 93
DYN_BLOCKS = (DYN_POCV_A, DYN_POCV_B, DYN_CBV_A, DYN_CBV_B)
(DYN_LIFT_STATE, DYN_PILOT_STATE, DYN_OMEGA, DYN_ZETA, DYN_INV_PILOT_TAU,
 DYN_PLAY_STATE, DYN_PLAY_WIDTH) = 0, 1, 2, 3, 4, 5, 6
VALVE_DYNAMICS = 100         # 1 when any valve is dynamic or feels a flow force (the right-hand side's one test)
# Flow forces (docs/model.md, "Flow forces"): per valve 2 cos(theta) / A_seat, 1/m^2 (times C_d A |dp|,
# the jet's closing pressure on the balance); 0: none.
FLOW_FORCE_POCV_A = 101
FLOW_FORCE_POCV_B = 102
FLOW_FORCE_CBV_A = 103
FLOW_FORCE_CBV_B = 104
# A force on the rod besides the load law, N, positive against extension (as F_L): an FMU's input
# F_ext (hydrosize.fmu), held over each communication step; 0 in every other run.
EXTERNAL_FORCE = 105
N_PARAMS = 106

# --- auxiliary outputs, computed alongside the derivative ----------------------
ACCELERATION = 0
P_PORT_A = 1              # pump port pressures (node plus line loss)
P_PORT_B = 2
Q_PORT_A = 3              # net flow out of pump port a (after leakage)
LOAD = 4                  # F_L, N
HYDRAULIC_FORCE = 5       # p_A A_a - p_B A_b, N
AREA_POCV_A = 6
AREA_POCV_B = 7
AREA_CBV_A_PILOT = 8      # A_3
AREA_CBV_A_CHECK = 9      # A_5
AREA_CBV_B_PILOT = 10     # A_4
AREA_CBV_B_CHECK = 11     # A_6
AREA_RELIEF_A = 12
AREA_RELIEF_B = 13
Q_CHARGE = 14             # net flow drawn from the charge circuit, m^3/s
FRICTION = 15
N_AUX = 16
