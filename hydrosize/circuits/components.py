"""Component laws of the two circuits, as pure jitted functions (SI units).

Each function is one equation of the thesis (chapter 3) or one documented
addition (see ``docs/model.md``). They are small so the circuit right-hand
side reads like the equations it implements.
"""
import math

from numba import njit

__all__ = ["clipped_linear_area", "clipped_linear_area_against_flow_force", "dead_band", "effective_bulk_modulus", "end_stop_force", "friction_force",
           "held_pressure_rate", "line_pressure_drop", "load_force", "orifice_flow", "pocv_area",
           "pocv_area_against_flow_force", "pocv_effective_pressure",
           "poppet_acceleration", "poppet_equilibrium_lift", "pump_displacement_flow", "relief_area"]

#: The seat and the stroke stop of a dynamic poppet are spring-dampers this many times
#: stiffer (in natural frequency) than the poppet's own spring, critically damped: a
#: poppet pressed shut by a pressure ten times its opening range sinks a tenth of its
#: stroke into the seat, quasi-statically (it lifts off as soon as the balance turns),
#: and does not bounce. Stiffer contacts cost RKC 14x more rejected substeps (ratio 20).
CONTACT_FREQUENCY_RATIO = 10.0
#: Penetration (fraction of the stroke) over which a contact's damping grows in.
CONTACT_DEPTH = 0.01


@njit(cache=True)
def orifice_flow(discharge_coeff, area_m2, dp_pa, sqrt_2_over_density, transition_sq_pa2):
    """Regularised orifice flow, m^3/s, positive in the direction of ``dp_pa``.

    ``Q = C_d A sqrt(2/rho) dp / (dp^2 + dp_tr^2)^(1/4)``: the turbulent law
    ``C_d A sign(dp) sqrt(2|dp|/rho)`` for ``|dp| >> dp_tr`` and a laminar
    (linear) law near ``dp = 0``, so the slope stays finite and smooth.
    ``sqrt(2/rho)`` and ``dp_tr^2`` come precomputed (parameter vector).

    Parameters
    ----------
    discharge_coeff : float
        Discharge coefficient ``C_d``, dimensionless.
    area_m2 : float
        Opening area ``A``, m^2; at or below zero the orifice is closed (no flow).
    dp_pa : float
        Pressure drop across the orifice, Pa (its sign gives the flow's direction).
    sqrt_2_over_density : float
        ``sqrt(2 / rho)`` of the oil, (m^3/kg)^(1/2) (``layout.SQRT_2_OVER_DENSITY``).
    transition_sq_pa2 : float
        Square of the laminar/turbulent transition pressure ``dp_tr^2``, Pa^2
        (``layout.ORIFICE_TRANSITION_SQ``).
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

    Parameters
    ----------
    p_valve_pa : float
        Pressure ``p_i`` of the node the valve sits on (its inlet), Pa.
    p_pilot_pa : float
        Pilot pressure (the opposite pump-side node), Pa.
    p_charge_pa : float
        Charge pressure ``p_c`` (the valve's outlet), Pa.
    pilot_ratio : float
        Pilot area ratio ``K_pilot``, dimensionless.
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

    Parameters
    ----------
    p_effective_pa : float
        Effective opening pressure ``p_e``, Pa (:func:`pocv_effective_pressure`).
    cracking_pa : float
        Cracking pressure ``p_cr``, Pa.
    full_open_pa : float
        Full-opening pressure ``p_max``, Pa.
    max_area_m2 : float
        Full-open area ``A_max``, m^2.
    area_gain_m2_per_pa : float
        Slope ``k`` of the opening ramp, m^2/Pa.
    """
    if p_effective_pa <= cracking_pa:
        return 0.0
    if p_effective_pa >= full_open_pa:
        return max_area_m2
    return min(area_gain_m2_per_pa * (p_effective_pa - cracking_pa), max_area_m2)


@njit(cache=True)
def pocv_area_against_flow_force(p_effective_pa, cracking_pa, full_open_pa, max_area_m2, area_gain_m2_per_pa,
                                 closing_pa_per_m2):
    """POCV opening area (eq. 3.10) with the jet's closing force, m^2: the area ``A`` that solves
    ``A = law(p_e - c A)``, ``c A`` the flow force over the seat's area.

    On the ramp ``A = k (p_e - p_cr) / (1 + k c)``; fully open where ``p_e - c A_max`` still reaches
    the law's jump to ``A_max`` (at ``p_max``, or at cracking for a snap-open law, ``p_max <= p_cr``).
    Between, where the ramp's answer would put the balance past the jump and the full stroke would put
    it below, no area solves the law exactly: the poppet rides the jump, opened just so far that the
    jet holds the balance there, ``A = (p_e - p_jump) / c`` (the mean a moving poppet chatters about).
    With ``c = 0`` it is :func:`pocv_area`.

    Parameters
    ----------
    p_effective_pa : float
        Effective opening pressure ``p_e``, Pa (:func:`pocv_effective_pressure`).
    cracking_pa : float
        Cracking pressure ``p_cr``, Pa.
    full_open_pa : float
        Full-opening pressure ``p_max``, Pa.
    max_area_m2 : float
        Full-open area ``A_max``, m^2.
    area_gain_m2_per_pa : float
        Slope ``k`` of the opening ramp, m^2/Pa.
    closing_pa_per_m2 : float
        ``c = 2 C_d cos(theta) |dp| / A_seat``, Pa/m^2: the flow force's pressure per m^2 of opening.
    """
    if p_effective_pa <= cracking_pa:
        return 0.0
    jump = max(full_open_pa, cracking_pa)
    if p_effective_pa - closing_pa_per_m2 * max_area_m2 >= jump:
        return max_area_m2
    ramp = min(area_gain_m2_per_pa * (p_effective_pa - cracking_pa)
               / (1.0 + area_gain_m2_per_pa * closing_pa_per_m2), max_area_m2)
    if p_effective_pa - closing_pa_per_m2 * ramp < jump:
        return ramp
    return (p_effective_pa - jump) / closing_pa_per_m2


@njit(cache=True)
def clipped_linear_area_against_flow_force(p_effective_pa, cracking_pa, area_gain_m2_per_pa, max_area_m2,
                                           closing_pa_per_m2):
    """:func:`clipped_linear_area` with the jet's closing force: ``k (p_e - p_cr) / (1 + k c)`` clipped
    to ``[0, A_max]``, the area that solves ``A = k (p_e - c A - p_cr)``, m^2.

    Parameters
    ----------
    p_effective_pa : float
        Effective opening pressure ``p_e``, Pa.
    cracking_pa : float
        Cracking pressure ``p_cr``, Pa.
    area_gain_m2_per_pa : float
        Slope ``k`` of the opening ramp, m^2/Pa.
    max_area_m2 : float
        Full-open area ``A_max``, m^2.
    closing_pa_per_m2 : float
        ``c = 2 C_d cos(theta) |dp| / A_seat``, Pa/m^2.
    """
    return clipped_linear_area(p_effective_pa, cracking_pa,
                               area_gain_m2_per_pa / (1.0 + area_gain_m2_per_pa * closing_pa_per_m2), max_area_m2)


@njit(cache=True)
def clipped_linear_area(p_effective_pa, cracking_pa, area_gain_m2_per_pa, max_area_m2):
    """Area ``k (p_e - p_cr)`` clipped to ``[0, A_max]`` (eqs. 3.20-3.22), m^2.

    Parameters
    ----------
    p_effective_pa : float
        Effective opening pressure ``p_e`` (for a CBV's check part: the
        pressure drop across it), Pa.
    cracking_pa : float
        Cracking pressure ``p_cr``, Pa.
    area_gain_m2_per_pa : float
        Slope ``k`` of the opening ramp, m^2/Pa.
    max_area_m2 : float
        Full-open area ``A_max``, m^2.
    """
    area = area_gain_m2_per_pa * (p_effective_pa - cracking_pa)
    if area <= 0.0:
        return 0.0
    if area >= max_area_m2:
        return max_area_m2
    return area


@njit(cache=True)
def line_pressure_drop(flow_m3_s, viscous_pa_s_m3, drag_pa_s2_m6):
    """Lumped line loss ``C_Tv Q + C_Tl Q|Q|`` (eq. 3.11), Pa, signed with Q.

    Parameters
    ----------
    flow_m3_s : float
        Flow ``Q`` through the line, m^3/s.
    viscous_pa_s_m3 : float
        Viscous (laminar) coefficient ``C_Tv``, Pa s/m^3.
    drag_pa_s2_m6 : float
        Quadratic (fitting) coefficient ``C_Tl``, Pa s^2/m^6.
    """
    return viscous_pa_s_m3 * flow_m3_s + drag_pa_s2_m6 * flow_m3_s * abs(flow_m3_s)


@njit(cache=True)
def friction_force(v_m_s, p_a_pa, p_b_pa, viscous_n_s_m, coulomb_n_per_pa, preload_n,
                   breakaway_ratio, stribeck_s_m, reg_velocity_m_s):
    """Stribeck + Coulomb + viscous friction (eqs. 3.5-3.6), N.

    ``sign(v)`` is regularised as ``v / sqrt(v^2 + v_reg^2)`` so a fixed-step
    integrator sees a finite slope at rest (an algebraic sigmoid: the shape
    of ``tanh`` at a third of its cost).

    Parameters
    ----------
    v_m_s : float
        Piston velocity, m/s.
    p_a_pa, p_b_pa : float
        Cap-side and rod-side chamber pressures, Pa (their sum loads the seals).
    viscous_n_s_m : float
        Viscous coefficient ``f_v``, N s/m.
    coulomb_n_per_pa : float
        Pressure coefficient ``f_c`` of the Coulomb force, N/Pa.
    preload_n : float
        Seal preload ``f_c0``, N: the Coulomb force at zero pressure.
    breakaway_ratio : float
        Breakaway over Coulomb force ``k_br`` at rest, dimensionless.
    stribeck_s_m : float
        Stribeck decay coefficient ``c_va``, s/m.
    reg_velocity_m_s : float
        Regularisation velocity ``v_reg`` of ``sign(v)``, m/s.
    """
    coulomb = preload_n + coulomb_n_per_pa * (p_a_pa + p_b_pa)
    stribeck = 1.0 + (breakaway_ratio - 1.0) * math.exp(-stribeck_s_m * abs(v_m_s))
    sign = v_m_s / math.sqrt(v_m_s * v_m_s + reg_velocity_m_s * reg_velocity_m_s)
    return coulomb * stribeck * sign + viscous_n_s_m * v_m_s


@njit(cache=True)
def load_force(x_m, law, stiffness_n_m, centre_m, constant_n):
    """External load F_L, N (positive opposes extension).

    law 0: none; 1: the backhoe arm's position spring ``c_m (M + M_arm) (x - x_c)``
    (Table 4.2 as read in docs/model.md; its slope comes in as ``stiffness_n_m``); 2: a constant force.

    Parameters
    ----------
    x_m : float
        Piston position from mid-stroke, m.
    law : int or float
        Load law code (``parameters.LOAD_LAWS``): 0 none, 1 position spring,
        2 constant; any other value gives no load.
    stiffness_n_m : float
        Slope of the position spring, N/m (law 1).
    centre_m : float
        Position ``x_c`` where the position spring's force is zero, m (law 1).
    constant_n : float
        The constant load, N (law 2).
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

    Parameters
    ----------
    x_m : float
        Piston position from mid-stroke, m.
    v_m_s : float
        Piston velocity, m/s.
    half_stroke_m : float
        Half the stroke, m: the stops sit at ``x = +/- half_stroke_m``.
    stiffness_n_m : float
        Contact stiffness, N/m.
    damping_n_s_m : float
        Contact damping, N s/m.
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
    vapour pressure (``inv_knee_per_pa = 1 / knee``).

    Parameters
    ----------
    p_pa : float
        Pressure of the oil volume, Pa (gauge).
    bulk_modulus_pa : float
        Bulk modulus ``K_oil`` of the oil, Pa.
    cavitation_pa : float
        Cavitation pressure ``p_cav`` (gauge), Pa, where the stiffness is down to 0.1 %.
    inv_knee_per_pa : float
        Inverse of the knee, the pressure band above ``p_cav`` over which the
        stiffness falls, 1/Pa.
    """
    fraction = (p_pa - cavitation_pa) * inv_knee_per_pa
    if fraction >= 1.0:
        return bulk_modulus_pa
    if fraction <= 1e-3:
        return 1e-3 * bulk_modulus_pa
    return fraction * bulk_modulus_pa


@njit(cache=True)
def dead_band(u_v, width_v):
    """Input dead band: zero inside ``|u| <= width``, shifted linear outside.

    Parameters
    ----------
    u_v : float
        Command, V.
    width_v : float
        Half-width of the dead band, V (0: none).
    """
    if u_v > width_v:
        return u_v - width_v
    if u_v < -width_v:
        return u_v + width_v
    return 0.0


@njit(cache=True)
def pump_displacement_flow(u_v, flow_gain_m3_s_per_v, dead_band_v, max_flow_m3_s):
    """Flow the swash plate is commanded to, m^3/s: ``k_pmp`` times the
    dead-banded command, saturated at the full displacement ``D omega``
    (a swash plate cannot tilt past its stop; ``max_flow_m3_s = inf``: no limit).

    Parameters
    ----------
    u_v : float
        Pump command, V.
    flow_gain_m3_s_per_v : float
        Pump flow per volt ``k_pmp``, m^3/s/V.
    dead_band_v : float
        Half-width of the input dead band, V (:func:`dead_band`).
    max_flow_m3_s : float
        Flow at full displacement ``D omega``, m^3/s (``inf``: no limit).
    """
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

    Parameters
    ----------
    p_pa : float
        Pressure of the node the valve sits on, Pa.
    setting_pa : float
        Cracking pressure (the setting), Pa.
    override_pa : float
        Pressure rise from cracking to full opening, Pa.
    max_area_m2 : float
        Full-open area, m^2.
    """
    fraction = (p_pa - setting_pa) / override_pa
    if fraction <= 0.0:
        return 0.0
    if fraction >= 1.0:
        return max_area_m2
    return fraction * max_area_m2


@njit(cache=True)
def poppet_equilibrium_lift(static_area_m2, p_effective_pa, cracking_pa, area_gain_m2_per_pa, max_area_m2):
    """Where a dynamic poppet's forces balance, as a fraction of its full stroke.

    Above cracking, the static law's area over ``A_max`` (so a poppet at rest
    opens exactly as the static valve does, eqs. 3.10 and 3.20-3.22). Below
    cracking, the force balance continued: ``k (p_e - p_cr) / A_max``, negative,
    so the closing force grows with the pressure holding the poppet shut and
    the seat (:func:`poppet_acceleration`) takes it.

    Parameters
    ----------
    static_area_m2 : float
        The static law's area at ``p_effective_pa``, m^2.
    p_effective_pa : float
        Effective opening pressure ``p_e``, Pa.
    cracking_pa : float
        Cracking pressure ``p_cr``, Pa.
    area_gain_m2_per_pa : float
        Slope ``k`` of the opening ramp, m^2/Pa.
    max_area_m2 : float
        Full-open area ``A_max``, m^2: the full stroke.
    """
    if p_effective_pa <= cracking_pa:
        return area_gain_m2_per_pa * (p_effective_pa - cracking_pa) / max_area_m2
    return static_area_m2 / max_area_m2


@njit(cache=True)
def held_pressure_rate(p_effective_pa, held_pa, hysteresis_pa, rate_per_s):
    """Rate of change of the effective pressure a poppet's seal friction holds it at, Pa/s.

    Hysteresis as a play (backlash) on the force balance: the held pressure
    ``p_h`` stays where it is while ``p_e <= p_h <= p_e + hysteresis``, and is
    pulled back into that band at ``rate_per_s`` once outside it; the valve's
    law then acts on ``p_h`` instead of ``p_e``. So the poppet opens as ``p_e``
    rises past cracking, as without hysteresis, and every opening it reaches
    (a ramp's, or a snap-open law's full stroke) is held until ``p_e`` has
    fallen ``hysteresis_pa`` below the pressure that gave it. A play, not a
    regularised Coulomb force: a poppet inside the band stays put instead of
    creeping.

    Parameters
    ----------
    p_effective_pa : float
        The effective opening pressure ``p_e`` the forces give, Pa.
    held_pa : float
        The held pressure ``p_h``, Pa.
    hysteresis_pa : float
        The play's width: how far below opening the poppet reseats, Pa.
    rate_per_s : float
        How fast the held pressure returns into the band, 1/s (stiff: the
        play is rate-independent in the limit).
    """
    if held_pa < p_effective_pa:
        return rate_per_s * (p_effective_pa - held_pa)
    if held_pa > p_effective_pa + hysteresis_pa:
        return rate_per_s * (p_effective_pa + hysteresis_pa - held_pa)
    return 0.0


@njit(cache=True)
def poppet_acceleration(lift, lift_rate_per_s, equilibrium_lift, omega_rad_s, damping_ratio):
    """Acceleration of a poppet's lift, 1/s^2 (lift as a fraction of full stroke).

    A damped mass on its spring, ``z'' = w^2 (z_eq - z) - 2 zeta w z'``, with
    the seat at ``z = 0`` and the stroke stop at ``z = 1``: spring-dampers
    ``CONTACT_FREQUENCY_RATIO`` times stiffer, critically damped once
    ``CONTACT_DEPTH`` in, that only push the poppet back.

    Parameters
    ----------
    lift : float
        Lift ``z``, fraction of the full stroke (0 seated, 1 fully open).
    lift_rate_per_s : float
        ``dz/dt``, 1/s.
    equilibrium_lift : float
        Where the forces on the poppet balance, fraction of the stroke
        (:func:`poppet_equilibrium_lift`).
    omega_rad_s : float
        Natural frequency of the poppet on its spring, rad/s.
    damping_ratio : float
        Damping ratio of its motion, -.
    """
    acceleration = omega_rad_s * (omega_rad_s * (equilibrium_lift - lift) - 2.0 * damping_ratio * lift_rate_per_s)
    if lift < 0.0 or lift > 1.0:
        contact = CONTACT_FREQUENCY_RATIO * omega_rad_s
        penetration = lift if lift < 0.0 else lift - 1.0
        # The contact's damping grows in over the first CONTACT_DEPTH of penetration
        # (Hunt and Crossley's idea): at first touch the force is zero, not a jump
        # that no step can straddle.
        engaged = min(abs(penetration) / CONTACT_DEPTH, 1.0)
        push = -contact * (contact * penetration + 2.0 * engaged * lift_rate_per_s)
        # A contact only pushes the poppet out of the seat or the stop, never holds it there.
        if (lift < 0.0 and push > 0.0) or (lift > 1.0 and push < 0.0):
            acceleration += push
    return acceleration
