"""The ``circuit`` section (configuration 1 or 2 and all its parameters), ``load`` and ``initial``.

Defaults are the thesis's rig (Table 4.2, section 5.2, the constants list)
or, where the thesis is silent, the default parameter set's values
(``hydrosize/specs/parameter_sets.py``) and the documented choices of ``docs/model.md``.
"""
from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

from pydantic import Field, model_validator

from hydrosize.specs.parameter_sets import default_value
from hydrosize.specs.base import Section

__all__ = ["ActuatorSpec", "CbvCircuitSpec", "CbvSpec", "EndStopSpec", "FlowForceSpec", "FluidSpec", "FrictionSpec",
           "InitialSpec", "LinesSpec", "LoadSpec", "OrificeSpec", "PocvCircuitSpec", "PocvSpec", "PumpSpec",
           "ReliefSpec", "ValveDynamicsSpec"]


class ActuatorSpec(Section):
    """Single-rod cylinder (Table 4.2)."""

    cap_area_m2: float = Field(31.67e-4, gt=0, le=0.1, description="Cap-side piston area A_a, m^2 (Table 4.2).")
    rod_side_area_m2: float = Field(23.75e-4, gt=0, le=0.1, description="Rod-side annulus area A_b, m^2 (Table 4.2).")
    stroke_m: float = Field(0.54, gt=0, le=10, description="Stroke L_s, m; x is measured from mid-stroke (Table 4.2).")
    dead_volume_a_m3: float = Field(5.0e-5, gt=0, le=0.1, description="Cap-side volume at full retraction (ports, cushion), m^3 (docs/model.md).")
    dead_volume_b_m3: float = Field(5.0e-5, gt=0, le=0.1, description="Rod-side volume at full extension, m^3 (docs/model.md).")
    equivalent_mass_kg: float = Field(80.0, gt=0, le=1e5, description="Moving mass of piston, rod and arm M_eq, kg (constants list).")

    @model_validator(mode="after")
    def _rod_smaller_than_cap(self):
        if self.rod_side_area_m2 >= self.cap_area_m2:
            raise ValueError("rod_side_area_m2 must be smaller than cap_area_m2 (a single-rod cylinder)")
        return self


class FluidSpec(Section):
    """Hydraulic oil."""

    bulk_modulus_pa: float = Field(1.2e9, gt=1e7, le=1e10, description="Oil bulk modulus K_oil, Pa (constants list).")
    density_kg_m3: float = Field(860.0, gt=100, le=2000, description="Oil density rho, kg/m^3 (constants list).")
    cavitation_pressure_pa: float = Field(-0.9e5, ge=-1.01325e5, le=0, description="Gauge pressure at which the oil's stiffness has fallen to 0.1 %, Pa (docs/model.md).")
    cavitation_knee_pa: float = Field(0.5e5, gt=0, le=1e6, description="Pressure band above cavitation_pressure_pa over which stiffness falls, Pa.")


class PumpSpec(Section):
    """Variable-displacement pump behind a first-order lag (eq. 6.7)."""

    flow_gain_m3_s_per_v: float = Field(105e-6, gt=0, le=1e-2, description="k_pmp, pump flow per volt, m^3/s/V (Table 4.2).")
    time_constant_s: float = Field(default_value("circuit.pump.time_constant_s"), gt=0, le=10,
                                   description="Swash-plate lag tau_p, s (not given in the thesis: the parameter set's).")
    input_dead_band_v: float = Field(0.0, ge=0, le=10, description="Dead band before the pump, V (experiments: 1.82 V; 0 = off).")
    leakage_m3_s_per_pa: float = Field(default_value("circuit.pump.leakage_m3_s_per_pa"), ge=0, le=1e-9,
                                       description="Cross-port internal leakage, m^3/s/Pa (the parameter set's).")
    displacement_m3_per_rev: Optional[float] = Field(
        default_value("circuit.pump.displacement_m3_per_rev"), gt=0, le=1e-2,
        description="Full displacement D, m^3/rev (Table 4.1: 28 cm^3/rev); with shaft_speed_rpm it caps "
                    "the commanded flow at D*omega. null: no limit.")
    shaft_speed_rpm: float = Field(1775.0, gt=0, le=1e5, description="Shaft speed, rpm (Table 4.1: 1775 rpm induction motor).")

    @property
    def max_flow_m3_s(self) -> float:
        """The displacement limit D*omega, m^3/s (inf without a displacement)."""
        if self.displacement_m3_per_rev is None:
            return float("inf")
        return self.displacement_m3_per_rev * self.shaft_speed_rpm / 60.0


class LinesSpec(Section):
    """Pump-to-actuator lines (eq. 3.11, eqs. 3.15-3.16)."""

    volume_a_m3: float = Field(default_value("circuit.lines.volume_a_m3"), gt=0, le=0.1,
                               description="Line volume pump port a to actuator side A (V_03), m^3 (the parameter set's).")
    volume_b_m3: float = Field(default_value("circuit.lines.volume_b_m3"), gt=0, le=0.1,
                               description="Line volume pump port b to actuator side B (V_04), m^3 (the parameter set's).")
    viscous_coefficient_pa_s_per_m3: float = Field(8.6e7, ge=0, le=1e12, description="C_Tv of eq. 3.11, Pa s/m^3 (Hagen-Poiseuille, 2 m of 1/2 in hose).")
    drag_coefficient_pa_s2_per_m6: float = Field(5.3e10, ge=0, le=1e15, description="C_Tl of eq. 3.11, Pa s^2/m^6 (two fittings).")


class FrictionSpec(Section):
    """Stribeck/Coulomb/viscous friction (eqs. 3.5-3.6)."""

    viscous_n_s_per_m: float = Field(2000.0, ge=0, le=1e7, description="f_v, N s/m (Table 4.2).")
    coulomb_pressure_coefficient_n_per_pa: float = Field(1e-6, ge=0, le=1e-2, description="f_c, N/Pa (Table 4.2).")
    preload_n: float = Field(250.0, ge=0, le=1e6, description="f_c0, seal preload force, N (Table 4.2).")
    breakaway_ratio: float = Field(1.5, ge=1, le=10, description="k_br, breakaway over Coulomb force, - (docs/model.md).")
    stribeck_coefficient_s_per_m: float = Field(100.0, ge=0, le=1e5, description="c_va, Stribeck decay, s/m (docs/model.md).")
    regularisation_velocity_m_s: float = Field(1e-3, gt=0, le=1, description="v_reg of sign(v) ~ v/sqrt(v^2 + v_reg^2), m/s.")


class EndStopSpec(Section):
    """Cylinder end stops at x = +/- stroke/2."""

    stiffness_n_per_m: float = Field(1e9, gt=0, le=1e12, description="Contact stiffness, N/m.")
    damping_n_s_per_m: float = Field(2e5, ge=0, le=1e9, description="Contact damping, N s/m.")


class ReliefSpec(Section):
    """Pressure-relief valves on both pump-side nodes, venting to charge."""

    setting_pa: float = Field(21e6, gt=0, le=1e8, description="Cracking pressure, Pa (docs/model.md).")
    override_pa: float = Field(2e6, gt=0, le=1e8, description="Pressure rise from cracking to full opening, Pa.")
    max_area_m2: float = Field(20e-6, gt=0, le=1e-2, description="Full-open area, m^2.")


class OrificeSpec(Section):
    """Regularisation shared by every orifice."""

    discharge_coefficient: float = Field(0.61, gt=0, le=1, description="C_d, - (constants list).")
    transition_pressure_pa: float = Field(1e4, gt=0, le=1e6, description="Laminar/turbulent transition dp_tr, Pa (docs/model.md).")


class ValveDynamicsSpec(Section):
    """How a valve's poppet moves (docs/model.md, "Valve dynamics").

    ``static``: the thesis's laws, the area follows the pressures at once.
    ``second_order``: the poppet is a damped mass on its spring, driven by the
    force balance the static law writes (its equilibrium is the static area),
    stopped by its seat and its full stroke; the pilot pressure reaches it
    through a first-order lag (the pilot line's orifice), and with
    hysteresis its seal friction holds it open until the balance has fallen
    ``hysteresis_pa`` below cracking.
    """

    model: Literal["static", "second_order"] = Field(
        "static", description="static: the area follows the static law at once (the thesis's equations); "
                              "second_order: a damped poppet with a lagged pilot.")
    natural_frequency_hz: float = Field(100.0, gt=0.1, le=5000,
                                        description="Undamped natural frequency of the poppet on its spring, Hz "
                                                    "(second_order; small cartridge poppets: 50-300 Hz).")
    damping_ratio: float = Field(0.7, gt=0, le=20, description="Damping ratio of the poppet's motion, - (second_order).")
    pilot_time_constant_s: float = Field(0.002, ge=0, le=1,
                                         description="Lag of the pilot pressure reaching the poppet, s "
                                                     "(second_order; 0: none).")
    hysteresis_pa: float = Field(
        0.0, ge=0, le=1e8,
        description="Seal friction as a pressure on the poppet's balance: it opens at cracking and reseats this "
                    "far below, Pa (second_order; 0: none). A friction force, so the same at any setting: a "
                    "catalogue's reseat share at its standard setting gives it (Sun counterbalance cartridges: "
                    "above 85 %, lower at lower settings). A CBV with it at or above cracking never reseats.")


class FlowForceSpec(Section):
    """The steady flow force on a valve's poppet (docs/model.md, "Flow forces").

    The jet through the opening pulls the poppet shut with ``2 C_d A |dp| cos(theta)``
    (von Mises; Merritt, "Hydraulic Control Systems", section 5.3): over the seat's area
    that is a pressure ``2 C_d cos(theta) A |dp| / A_seat`` taken off the opening balance,
    so the opening at a given effective pressure shrinks as the pressure drop grows. The
    thesis's laws have none (``seat_area_m2`` 0, the default).
    """

    seat_area_m2: float = Field(
        0.0, ge=0, le=1e-2,
        description="Area the opening pressure acts on, m^2 (0: no flow force, the thesis's laws; the force grows "
                    "as the seat shrinks). A poppet's seat is about its full-open flow area (the curtain area at a "
                    "quarter of the seat's diameter equals the seat's): 44 mm^2 for Table 4.2's POCVs.")
    jet_angle_deg: float = Field(69.0, ge=0, lt=90,
                                 description="Angle of the jet to the poppet's axis, degrees (69: a sharp-edged "
                                             "orifice, von Mises); a flow-force-compensated poppet has a larger one.")

    def closing_pa_per_m2(self, discharge_coefficient: float) -> float:
        """The flow force's pressure on the balance per unit of ``A |dp|``, ``2 C_d cos(theta) / A_seat``,
        1/m^2 (0 without a seat area).

        Parameters
        ----------
        discharge_coefficient : float
            The orifice's C_d, -.
        """
        if self.seat_area_m2 == 0.0:
            return 0.0
        return 2.0 * discharge_coefficient * math.cos(math.radians(self.jet_angle_deg)) / self.seat_area_m2


class PocvSpec(Section):
    """Pilot-operated check valve (eqs. 3.7-3.10). Defaults: section 5.2, before optimisation."""

    pilot_ratio: float = Field(3.0, gt=0, le=50, description="K_pilot, - (baseline 3; Table 5.1 searches 1-5).")
    cracking_pressure_pa: float = Field(2.0e5, ge=0, le=1e8, description="p_cr, Pa (baseline 2e5).")
    full_open_pressure_pa: float = Field(
        7.28e5, gt=0, le=1e8,
        description="p_max, Pa (p_cr + A_max/k with the constants list's k). At or below p_cr the "
                    "valve snaps fully open at cracking (eq. 3.10 as written; Table 5.1 searches both).")
    max_area_m2: float = Field(0.44e-4, gt=0, le=1e-2, description="A_max, m^2 (44 mm^2, section 5.2).")
    area_gain_m2_per_pa: float = Field(8.33e-11, gt=0, le=1e-6, description="k, m^2/Pa (constants list).")
    dynamics: ValveDynamicsSpec = Field(default_factory=ValveDynamicsSpec,
                                        description="The poppet's motion: static (eq. 3.10 at once) or second order.")
    flow_force: FlowForceSpec = Field(default_factory=FlowForceSpec,
                                      description="The jet's closing force on the poppet (default none).")



_CBV_SIDE_DEFAULTS = {
    "cbv_a": {"screw_turns": 2.0, "area_gain_m2_per_pa": 3.4878e-11},
    "cbv_b": {"screw_turns": 1.5, "area_gain_m2_per_pa": 4.296e-11},
}


class CbvSpec(Section):
    """Counterbalance valve (eqs. 3.17-3.24). Defaults: section 5.2 and 5.4."""

    pilot_ratio: float = Field(1.0, gt=0, le=50, description="K_pilot, - (baseline 1; Table 5.1 searches 0.5-10).")
    screw_turns: float = Field(2.0, ge=0, le=5, description="Adjustment screw s, turns, 0-5 (baseline A 2.0, B 1.5).")
    min_setting_pa: float = Field(1.37e6, ge=0, le=1e8, description="p_min_set, cracking at zero turns, Pa (200 psi).")
    pressure_per_turn_pa: float = Field(1.65e6, ge=0, le=1e8, description="p_turn, Pa per turn (240 psi).")
    area_gain_m2_per_pa: float = Field(3.4878e-11, gt=0, le=1e-6, description="k_3/k_4, m^2/Pa (section 5.2: A 3.4878e-11, B 4.296e-11).")
    max_area_m2: float = Field(38.7e-6, gt=0, le=1e-2, description="A_max3/A_max4, m^2 (38.7 mm^2).")
    check_cracking_pressure_pa: float = Field(0.3e5, ge=0, le=1e7, description="Cracking of the check part A_5/A_6, Pa (not given; docs/model.md).")
    check_area_gain_m2_per_pa: float = Field(1.935e-10, gt=0, le=1e-6, description="k_5/k_6, m^2/Pa: full open 2 bar above cracking.")
    check_max_area_m2: float = Field(38.7e-6, gt=0, le=1e-2, description="Full-open area of the check part, m^2.")
    dynamics: ValveDynamicsSpec = Field(
        default_factory=ValveDynamicsSpec,
        description="The main (pilot-assisted) poppet's motion: static (eqs. 3.20-3.21 at once) or second "
                    "order; the check part stays static.")
    flow_force: FlowForceSpec = Field(default_factory=FlowForceSpec,
                                      description="The jet's closing force on the main poppet (default none).")

    @property
    def cracking_pressure_pa(self) -> float:
        """p_cr = p_min_set + s * p_turn (eqs. 3.23-3.24), Pa."""
        return self.min_setting_pa + self.screw_turns * self.pressure_per_turn_pa


class _CircuitCommon(Section):
    actuator: ActuatorSpec = Field(default_factory=ActuatorSpec)
    fluid: FluidSpec = Field(default_factory=FluidSpec)
    pump: PumpSpec = Field(default_factory=PumpSpec)
    lines: LinesSpec = Field(default_factory=LinesSpec)
    friction: FrictionSpec = Field(default_factory=FrictionSpec)
    end_stops: EndStopSpec = Field(default_factory=EndStopSpec)
    relief: ReliefSpec = Field(default_factory=ReliefSpec)
    orifice: OrificeSpec = Field(default_factory=OrificeSpec)
    charge_pressure_pa: float = Field(14.48e5, gt=0, le=1e7, description="Charge pressure p_c, Pa (Table 4.2).")
    pocv_a: PocvSpec = Field(default_factory=PocvSpec, description="POCV on side a, piloted by side b.")
    pocv_b: PocvSpec = Field(default_factory=PocvSpec, description="POCV on side b, piloted by side a.")


class PocvCircuitSpec(_CircuitCommon):
    """Configuration 1 (section 3.1): pump, two cross-piloted POCVs to charge."""

    configuration: Literal[1] = Field(description="1: pilot-operated check valves (section 3.1).")


class CbvCircuitSpec(_CircuitCommon):
    """Configuration 2 (section 3.2): configuration 1 plus two counterbalance valves."""

    configuration: Literal[2] = Field(description="2: counterbalance valves (section 3.2).")
    cbv_a: CbvSpec = Field(default_factory=lambda: CbvSpec(**_CBV_SIDE_DEFAULTS["cbv_a"]),
                           description="CBV on line A, piloted by pump-side node b.")
    cbv_b: CbvSpec = Field(default_factory=lambda: CbvSpec(**_CBV_SIDE_DEFAULTS["cbv_b"]),
                           description="CBV on line B, piloted by pump-side node a.")

    @model_validator(mode="before")
    @classmethod
    def _side_defaults(cls, data):
        # Side A and B differ in their thesis defaults; a partial section
        # keeps its own side's defaults for the keys it leaves out.
        if isinstance(data, dict):
            data = dict(data)
            for side, defaults in _CBV_SIDE_DEFAULTS.items():
                if isinstance(data.get(side), dict):
                    data[side] = {**defaults, **data[side]}
        return data


CircuitSpec = Annotated[Union[PocvCircuitSpec, CbvCircuitSpec], Field(discriminator="configuration")]


class LoadSpec(Section):
    """External load on the piston (positive opposes extension)."""

    attached_mass_kg: float = Field(245.0, ge=0, le=1e5, description="Attached mass M, kg (thesis: 0-368).")
    law: Literal["position_spring", "constant", "none"] = Field(
        "position_spring",
        description="position_spring: F_L = c_m (M + arm_mass_kg)(x - x_c), the swinging arm (Table 4.2); "
                    "constant: F_L = force_n; none: F_L = 0.")
    coefficient_n_per_kg_m: float = Field(95.3, ge=0, le=1e6, description="c_m, N/(kg m) (Table 4.2).")
    arm_mass_kg: float = Field(
        default_value("load.arm_mass_kg"), ge=0, le=1e5,
        description="Mass of the arm itself swinging with the attached mass, counted in the position load "
                    "F_L = c_m (M + arm_mass_kg)(x - x_c), kg (the parameter set's: 80, the rig's M_eq; it does "
                    "not follow actuator.equivalent_mass_kg. Table 4.2 read literally counts the attached mass only: 0).")
    centre_position_m: float = Field(0.0, description="x_c, position where the arm hangs vertically, m from mid-stroke.")
    force_n: float = Field(0.0, ge=-1e7, le=1e7, description="Load for law 'constant', N.")

    @property
    def position_stiffness_n_per_m(self) -> float:
        """c_m (M + arm mass), N/m: the slope of law 'position_spring'."""
        return self.coefficient_n_per_kg_m * (self.attached_mass_kg + self.arm_mass_kg)


class InitialSpec(Section):
    """Initial condition: at rest."""

    position_m: float = Field(0.0, description="Initial piston position from mid-stroke, m.")
    pressures: Literal["equilibrium", "charge"] = Field(
        "equilibrium",
        description="equilibrium: chamber pressures balance the load at rest, the lower one at "
                    "charge pressure; charge: every node at charge pressure.")
