"""Component laws of the two circuits, as pure jitted functions (SI units).

Each function is one equation of the thesis (chapter 3) or one documented
addition (see ``docs/model.md``). They are small so the circuit right-hand
side reads like the equations it implements.
"""
import math

from numba import njit

__all__ = ["clipped_linear_area", "dead_band", "effective_bulk_modulus", "end_stop_force", "friction_force",
           "line_pressure_drop", "load_force", "orifice_flow", "pocv_area", "pocv_effective_pressure",
           "pump_displacement_flow", "relief_area"]


@njit(cache=True)
def orifice_flow(discharge_coeff, area_m2, dp_pa, sqrt_2_over_density, transition_sq_pa2):
    """Regularised orifice flow, m^3/s, positive in the direction of ``dp_pa``.

    ``Q = C_d A sqrt(2/rho) dp / (dp^2 + dp_tr^2)^(1/4)``: the turbulent law
    ``C_d A sign(dp) sqrt(2|dp|/rho)`` for ``|dp| >> dp_tr`` and a laminar
    (linear) law near ``dp = 0``, so the slope stays finite and smooth.
    ``sqrt(2/rho)`` and ``dp_tr^2`` come precomputed (parameter vector).
    """
    if area_m2 <= 0.0:
        return 0.0
    return (discharge_coeff * area_m2 * sqrt_2_over_density * dp_pa
            / math.sqrt(math.sqrt(dp_pa * dp_pa + transition_sq_pa2)))


@njit(cache=True)
def pocv_effective_pressure(p_valve_pa, p_pilot_pa, p_charge_pa, pilot_ratio):
    """Effective opening pressure of a pilot-operated check valve (eq. 3.9), Pa.

    The poppet's force balance ``K max(p_pilot - p_c, 0) + (p_c - p_i)``:
    the pilot piston pushes it open, the pressure across it pushes it open
    in the make-up direction. For ``p_i >= p_c`` (pilot mode) this is eq. 3.9
    exactly; below charge pressure (check mode) it keeps the pilot term that
    eq. 3.9's "else p_c - p_i" drops. As printed, eq. 3.9 jumps from open to
    closed as ``p_i`` crosses ``p_c`` with the pilot up, which makes the
    valve chatter about charge pressure (docs/model.md).
    """
    pilot = p_pilot_pa - p_charge_pa
    if pilot < 0.0:
        pilot = 0.0
    return pilot_ratio * pilot + (p_charge_pa - p_valve_pa)


@njit(cache=True)
def pocv_area(p_effective_pa, cracking_pa, full_open_pa, max_area_m2, area_gain_m2_per_pa):
    """POCV opening area (eq. 3.10), m^2.

    Closed at or below cracking, ``k (p_e - p_cr)`` between cracking and full
    opening, ``A_max`` at and above full opening. ``k``, ``p_cr``, ``p_max``
    and ``A_max`` are independent, so the law may jump up to ``A_max`` at
    ``p_max`` (as written in the thesis, and as the optimiser of chapter 5
    sees it). The ramp is capped at ``A_max``: a poppet cannot open wider
    than its full stroke, and eq. 3.10 read literally lets the optimiser
    pick a ramp that reaches tens of times the valve's port area before
    dropping back to ``A_max`` at ``p_max`` (docs/model.md).
    """
    if p_effective_pa <= cracking_pa:
        return 0.0
    if p_effective_pa >= full_open_pa:
        return max_area_m2
    return min(area_gain_m2_per_pa * (p_effective_pa - cracking_pa), max_area_m2)


@njit(cache=True)
def clipped_linear_area(p_effective_pa, cracking_pa, area_gain_m2_per_pa, max_area_m2):
    """Area ``k (p_e - p_cr)`` clipped to ``[0, A_max]`` (eqs. 3.20-3.22), m^2."""
    area = area_gain_m2_per_pa * (p_effective_pa - cracking_pa)
    if area <= 0.0:
        return 0.0
    if area >= max_area_m2:
        return max_area_m2
    return area


@njit(cache=True)
def line_pressure_drop(flow_m3_s, viscous_pa_s_m3, drag_pa_s2_m6):
    """Lumped line loss ``C_Tv Q + C_Tl Q|Q|`` (eq. 3.11), Pa, signed with Q."""
    return viscous_pa_s_m3 * flow_m3_s + drag_pa_s2_m6 * flow_m3_s * abs(flow_m3_s)


@njit(cache=True)
def friction_force(v_m_s, p_a_pa, p_b_pa, viscous_n_s_m, coulomb_n_per_pa, preload_n,
                   breakaway_ratio, stribeck_s_m, reg_velocity_m_s):
    """Stribeck + Coulomb + viscous friction (eqs. 3.5-3.6), N.

    ``sign(v)`` is regularised as ``v / sqrt(v^2 + v_reg^2)`` so a fixed-step
    integrator sees a finite slope at rest (an algebraic sigmoid: the shape
    of ``tanh`` at a third of its cost).
    """
    coulomb = preload_n + coulomb_n_per_pa * (p_a_pa + p_b_pa)
    stribeck = 1.0 + (breakaway_ratio - 1.0) * math.exp(-stribeck_s_m * abs(v_m_s))
    sign = v_m_s / math.sqrt(v_m_s * v_m_s + reg_velocity_m_s * reg_velocity_m_s)
    return coulomb * stribeck * sign + viscous_n_s_m * v_m_s


@njit(cache=True)
def load_force(x_m, law, stiffness_n_m, centre_m, constant_n):
    """External load F_L, N (positive opposes extension).

    law 0: none; 1: the backhoe arm's position spring ``c_m M (x - x_c)``
    (Table 4.2 as read in docs/model.md); 2: a constant force.
    """
    if law == 1:
        return stiffness_n_m * (x_m - centre_m)
    if law == 2:
        return constant_n
    return 0.0


@njit(cache=True)
def end_stop_force(x_m, v_m_s, half_stroke_m, stiffness_n_m, damping_n_s_m):
    """Contact force of the cylinder's end stops, N (positive pushes to extend).

    A stiff spring-damper that only pushes the piston back into the stroke.
    """
    if x_m > half_stroke_m:
        force = -stiffness_n_m * (x_m - half_stroke_m) - damping_n_s_m * v_m_s
        return force if force < 0.0 else 0.0
    if x_m < -half_stroke_m:
        force = stiffness_n_m * (-half_stroke_m - x_m) - damping_n_s_m * v_m_s
        return force if force > 0.0 else 0.0
    return 0.0


@njit(cache=True)
def effective_bulk_modulus(p_pa, bulk_modulus_pa, cavitation_pa, inv_knee_per_pa):
    """Oil stiffness, Pa: ``K_oil`` above ``p_cav + knee``, falling linearly
    to 0.1 % of it at ``p_cav`` so a chamber cannot be pulled far below
    vapour pressure (``inv_knee_per_pa = 1 / knee``)."""
    fraction = (p_pa - cavitation_pa) * inv_knee_per_pa
    if fraction >= 1.0:
        return bulk_modulus_pa
    if fraction <= 1e-3:
        return 1e-3 * bulk_modulus_pa
    return fraction * bulk_modulus_pa


@njit(cache=True)
def dead_band(u_v, width_v):
    """Input dead band: zero inside ``|u| <= width``, shifted linear outside."""
    if u_v > width_v:
        return u_v - width_v
    if u_v < -width_v:
        return u_v + width_v
    return 0.0


@njit(cache=True)
def pump_displacement_flow(u_v, flow_gain_m3_s_per_v, dead_band_v, max_flow_m3_s):
    """Flow the swash plate is commanded to, m^3/s: ``k_pmp`` times the
    dead-banded command, saturated at the full displacement ``D omega``
    (a swash plate cannot tilt past its stop; ``max_flow_m3_s = inf``: no limit)."""
    flow = flow_gain_m3_s_per_v * dead_band(u_v, dead_band_v)
    if flow > max_flow_m3_s:
        return max_flow_m3_s
    if flow < -max_flow_m3_s:
        return -max_flow_m3_s
    return flow


@njit(cache=True)
def relief_area(p_pa, setting_pa, override_pa, max_area_m2):
    """Pressure-relief valve area, m^2: opens linearly over ``override`` above ``setting``.

    Divides rather than multiplying by a precomputed ``1 / override``: the
    area feeds the flow sums of the pressure derivatives, where a one-ulp
    change can be amplified by cancellation past round-off.
    """
    fraction = (p_pa - setting_pa) / override_pa
    if fraction <= 0.0:
        return 0.0
    if fraction >= 1.0:
        return max_area_m2
    return fraction * max_area_m2
