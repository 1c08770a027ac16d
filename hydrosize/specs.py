"""The case spec: pydantic models of the YAML files every stage reads.

One file describes one case. Sections: ``circuit`` (configuration 1 or 2
and all its parameters), ``load``, ``initial``, ``signal``, ``solver``,
``metrics`` and ``output``; later stages add their own sections beside
these. Unknown keys are rejected everywhere. Every physical field carries
its unit in its name; defaults are the thesis's rig (Table 4.2, section 5.2,
the constants list) or, where the thesis is silent, the documented choices
of ``docs/model.md``.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

import yaml
from pydantic import (AfterValidator, BaseModel, Field, ValidationError, field_validator,
                      model_validator)

from hydrosize.errors import SpecError
from hydrosize.specbase import Section
from hydrosize.qft.spec import QftSpec

SCHEMA_VERSION = 1


def check_workers(value: int) -> int:
    """A worker count: a positive number of processes, or -1 for every core."""
    if value == 0 or value < -1:
        raise ValueError("workers must be a positive number of processes, or -1 for every core")
    return value


WorkerCount = Annotated[int, Field(le=1024), AfterValidator(check_workers)]


# --------------------------------------------------------------------------- circuit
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
    time_constant_s: float = Field(0.03, gt=0, le=10, description="Swash-plate lag tau_p, s (not given in the thesis; docs/model.md).")
    input_dead_band_v: float = Field(0.0, ge=0, le=10, description="Dead band before the pump, V (experiments: 1.82 V; 0 = off).")
    leakage_m3_s_per_pa: float = Field(1e-12, ge=0, le=1e-9, description="Cross-port internal leakage, m^3/s/Pa (docs/model.md).")


class LinesSpec(Section):
    """Pump-to-actuator lines (eq. 3.11, eqs. 3.15-3.16)."""

    volume_a_m3: float = Field(1.3e-4, gt=0, le=0.1, description="Line volume pump port a to actuator side A (V_03), m^3: 1 m of 1/2 in hose.")
    volume_b_m3: float = Field(1.3e-4, gt=0, le=0.1, description="Line volume pump port b to actuator side B (V_04), m^3.")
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


# --------------------------------------------------------------------------- load, initial
class LoadSpec(Section):
    """External load on the piston (positive opposes extension)."""

    attached_mass_kg: float = Field(245.0, ge=0, le=1e5, description="Attached mass M, kg (thesis: 0-368).")
    law: Literal["position_spring", "constant", "none"] = Field(
        "position_spring",
        description="position_spring: F_L = c_m M (x - x_c), the swinging arm (Table 4.2); "
                    "constant: F_L = force_n; none: F_L = 0.")
    coefficient_n_per_kg_m: float = Field(95.3, ge=0, le=1e6, description="c_m, N/(kg m) (Table 4.2).")
    centre_position_m: float = Field(0.0, description="x_c, position where the arm hangs vertically, m from mid-stroke.")
    force_n: float = Field(0.0, ge=-1e7, le=1e7, description="Load for law 'constant', N.")


class InitialSpec(Section):
    """Initial condition: at rest."""

    position_m: float = Field(0.0, description="Initial piston position from mid-stroke, m.")
    pressures: Literal["equilibrium", "charge"] = Field(
        "equilibrium",
        description="equilibrium: chamber pressures balance the load at rest, the lower one at "
                    "charge pressure; charge: every node at charge pressure.")


# --------------------------------------------------------------------------- signals
class _SignalCommon(Section):
    amplitude_v: float = Field(2.0, ge=-10, le=10, description="Amplitude, V.")
    offset_v: float = Field(0.0, ge=-10, le=10, description="Constant added to the signal, V.")
    dead_band_compensation_v: float = Field(
        0.0, ge=0, le=10,
        description="Added as sign(u)*value to every non-zero command, V (1.82 V on the rig).")


class StepSignal(_SignalCommon):
    """u = amplitude for t >= start_s."""

    kind: Literal["step"]
    start_s: float = Field(0.5, ge=0, description="Step time, s.")
    duration_s: float = Field(5.0, gt=0, le=3600, description="Record length, s.")


class SquareSignal(_SignalCommon):
    """Alternating step: +amplitude, -amplitude, ... each for half a period."""

    kind: Literal["square"]
    period_s: float = Field(4.0, gt=0, description="Period, s.")
    start_s: float = Field(0.5, ge=0, description="Time of the first step, s.")
    duration_s: float = Field(12.5, gt=0, le=3600, description="Record length, s.")


class MultistepSignal(_SignalCommon):
    """Multistep polynomial: holds between levels joined by quintic ramps.

    ``u = offset + amplitude * l(t)``: level ``l_k`` is held for ``hold_s``,
    then ``l(t) = l_k + (l_{k+1} - l_k) S(tau)`` over ``ramp_s`` with
    ``S(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero slope and curvature at
    both ends). The default levels extend, retract through the centre and
    extend back, visiting quadrants 1, 4, 3, 2 under the arm load.
    """

    kind: Literal["multistep"]
    amplitude_v: float = Field(1.5, ge=-10, le=10, description="Scale of the levels, V.")
    levels: list[float] = Field(
        [0, 0.5, 1, 0.5, 0, -0.5, -1, -0.5, 0, 0.5, 1, 0.5, 0], min_length=2,
        description="Normalised levels (-1..1), visited in order.")
    hold_s: float = Field(1.0, gt=0, le=600, description="Hold time at each level, s.")
    ramp_s: float = Field(0.5, gt=0, le=600, description="Ramp time between levels, s.")

    @field_validator("levels")
    @classmethod
    def _normalised(cls, levels):
        if any(abs(level) > 1 for level in levels):
            raise ValueError("levels are normalised: each must lie in [-1, 1]")
        return levels

    @property
    def duration_s(self) -> float:
        return len(self.levels) * self.hold_s + (len(self.levels) - 1) * self.ramp_s


class ChirpSignal(_SignalCommon):
    """The thesis's exponential chirp (eqs. 6.10-6.11) with fades and noise."""

    kind: Literal["chirp"]
    amplitude_v: float = Field(2.68, ge=-10, le=10, description="Amplitude, V (thesis 1.18, 2.68, 4.18).")
    negative_amplitude_v: Optional[float] = Field(
        None, ge=0, le=10,
        description="Amplitude of the negative half-waves, V, for the asymmetric chirp (thesis 2.28); "
                    "default: amplitude_v.")
    omega_min_rad_s: float = Field(0.376, gt=0, description="omega_min, rad/s.")
    omega_max_rad_s: float = Field(18.85, gt=0, description="omega_max, rad/s.")
    duration_s: float = Field(70.0, gt=0, le=3600, description="Record length T, s.")
    h1: float = Field(4.0, gt=0, le=20, description="H_1 of eq. 6.11, -.")
    fade_in_fraction: float = Field(0.25, ge=0, le=1, description="Raised-cosine fade-in, fraction of T.")
    fade_out_fraction: float = Field(0.33, ge=0, le=1, description="Raised-cosine fade-out, fraction of T.")
    noise_fraction: float = Field(0.10, ge=0, le=1, description="White noise RMS over amplitude, -.")
    noise_seed: int = Field(0, ge=0, description="Seed of the noise generator.")

    @model_validator(mode="after")
    def _consistent(self):
        if self.omega_max_rad_s <= self.omega_min_rad_s:
            raise ValueError("omega_max_rad_s must exceed omega_min_rad_s")
        if self.fade_in_fraction + self.fade_out_fraction > 1:
            raise ValueError("fade_in_fraction + fade_out_fraction must not exceed 1")
        return self


class CsvSignal(_SignalCommon):
    """A user record: CSV with columns ``t,u`` (s, V), linearly interpolated."""

    kind: Literal["csv"]
    amplitude_v: float = Field(1.0, ge=-10, le=10, description="Scale applied to the file's u column, -.")
    path: str = Field(description="CSV file, relative to the spec's folder; header t,u.")


SignalSpec = Annotated[Union[StepSignal, SquareSignal, MultistepSignal, ChirpSignal, CsvSignal],
                       Field(discriminator="kind")]


# --------------------------------------------------------------------------- solver, metrics, output
# Defaults per configuration, measured on the shipped cases (docs/benchmarks.md):
# steps are the largest that pass the convergence test of tests/test_integrator.py.
# Configuration 1 (stiff only along the real axis: a chamber relaxing through an
# open POCV) runs RKC, 3.7-5.1x faster than RK4 at RK4's accuracy; configuration 2
# (stiff line nodes behind the CBVs, violent CBV chatter) runs TR-BDF2, twice as
# fast as RKC there and 13-20x faster than RK4. The substepping methods take a
# whole number of steps per output sample, none longer than their default.
DEFAULT_METHOD = {1: "rkc", 2: "trbdf2"}
DEFAULT_STEP_S = {"rk4": {1: 1e-4, 2: 2e-5}, "trbdf2": {1: 2.5e-4, 2: 1e-3}, "rkc": {1: 1e-3, 2: 1e-3}}
DEFAULT_RTOL = {"trbdf2": {1: 1e-6, 2: 1e-5}, "rkc": {1: 1e-6, 2: 1e-5}, "rk4": {1: None, 2: None}}
SUBSTEPPING_METHODS = ("trbdf2", "rkc")


class SolverSpec(Section):
    """Fixed-step integration: RKC or TR-BDF2 (with local substepping), or RK4."""

    method: Optional[Literal["rkc", "trbdf2", "rk4"]] = Field(
        None,
        description="rkc: explicit second-order Runge-Kutta-Chebyshev, its stage count set by the stiffness, "
                    "halving its step locally where its error estimate asks; trbdf2: L-stable implicit "
                    "TR-BDF2 with Newton iterations and the same local halving; rk4: classical explicit "
                    "Runge-Kutta. Default rkc for configuration 1, trbdf2 for configuration 2.")
    step_s: Optional[float] = Field(
        None, gt=0, le=0.01,
        description="Integration step, s. Default for rkc 1e-3; for trbdf2 2.5e-4 (configuration 1) or 1e-3 "
                    "(configuration 2); rkc and trbdf2 shorten it to a whole number of steps per output "
                    "sample. For rk4 1e-4 (configuration 1) or 2e-5 (configuration 2).")
    rtol: Optional[float] = Field(
        None, gt=0, le=1e-2,
        description="rkc and trbdf2: relative tolerance on the local error estimate that decides where a step "
                    "is split (each state's scale is its magnitude plus a typical value), -. Default 1e-6 "
                    "(configuration 1), 1e-5 (configuration 2).")
    output_rate_hz: float = Field(1000.0, gt=0, le=1e6, description="Rate of the saved series and of the jerk, Hz.")


class MetricsSpec(Section):
    """How jerk and quadrants are computed from the run."""

    jerk_filter: Literal["butterworth", "none"] = Field(
        "butterworth", description="Zero-phase low-pass on acceleration before differentiating.")
    jerk_cutoff_hz: float = Field(50.0, gt=0, description="Low-pass cut-off, Hz (below half the output rate).")
    jerk_filter_order: int = Field(2, ge=1, le=8, description="Butterworth order.")
    rest_velocity_m_s: float = Field(2e-3, ge=0, le=1, description="Below this speed the quadrant is 0 (at rest), m/s.")


class OutputSpec(Section):
    """Where artefacts go."""

    directory: Optional[str] = Field(
        None, description="Folder for the artefacts; default runs/<spec file stem>, relative to the working folder.")


# --------------------------------------------------------------------------- optimize
# Table 5.1: the search space of each configuration, by circuit parameter.
TABLE_5_1_BOUNDS = {
    1: {"pocv_a.pilot_ratio": (1.0, 5.0), "pocv_b.pilot_ratio": (1.0, 5.0),
        "pocv_a.cracking_pressure_pa": (0.3e5, 7.0e5), "pocv_b.cracking_pressure_pa": (0.3e5, 7.0e5),
        "pocv_a.full_open_pressure_pa": (0.75e5, 17.5e5), "pocv_b.full_open_pressure_pa": (0.75e5, 17.5e5),
        "pocv_a.max_area_m2": (0.10e-4, 0.44e-4), "pocv_b.max_area_m2": (0.10e-4, 0.44e-4),
        "pocv_a.area_gain_m2_per_pa": (2.0e-11, 5.0e-10), "pocv_b.area_gain_m2_per_pa": (2.0e-11, 5.0e-10)},
    2: {"cbv_a.pilot_ratio": (0.5, 10.0), "cbv_b.pilot_ratio": (0.5, 10.0),
        "cbv_a.screw_turns": (0.0, 5.0), "cbv_b.screw_turns": (0.0, 5.0)},
}


class OptimizeLoad(Section):
    """One load of the design objective and its weight."""

    attached_mass_kg: float = Field(ge=0, le=1e5, description="Attached mass, kg.")
    weight: float = Field(1.0, gt=0, le=1e6, description="Weight in the weighted mean RMS jerk, -.")


class MnmOptions(Section):
    """Settings of MNM (section 5.3; docs/optimize.md)."""

    beta_b: float = Field(4.0, ge=1, le=1e3, description="Simplex-size coefficient beta_B (eq. 5.10): edges are the box width over it, -.")
    max_restarts: int = Field(15, ge=1, le=1000, description="Local runs in all, the first from the box centroid included (thesis: 15).")
    xatol: float = Field(1e-3, gt=0, le=1, description="A local run has converged when its simplex spans less than this fraction of the box ...")
    fatol_m_s3: float = Field(0.05, ge=0, description="... and its RMS-jerk values lie within this of the best, m/s^3.")
    max_local_evals: Optional[int] = Field(None, ge=2, description="Evaluation cap of each local run; default 200 n.")
    adaptive: Optional[bool] = Field(None, description="Dimension-dependent Nelder-Mead coefficients (Gao & Han 2012); default: on for 5 or more parameters.")


class PsoOptions(Section):
    """Settings of the SPSO-2011 swarm."""

    swarm_size: int = Field(40, ge=2, le=10000, description="Particles.")
    max_iter: int = Field(200, ge=1, le=100000, description="Iterations at most.")
    informants: int = Field(3, ge=1, le=100, description="Particles each one informs.")
    patience: int = Field(30, ge=1, description="Stop after this many iterations without improvement.")
    polish: bool = Field(True, description="Refine the best point by a bounded Nelder-Mead.")


class CmaesOptions(Section):
    """Settings of BIPOP-CMA-ES (the ``cma`` package)."""

    sigma0: float = Field(0.25, gt=0, le=1, description="Initial step size as a fraction of the box.")
    restarts: int = Field(9, ge=0, le=100, description="Restarts with changing population sizes.")
    bipop: bool = Field(True, description="BIPOP's two restart regimes.")


class OptimizeSpec(Section):
    """Valve sizing: minimise the weighted mean RMS jerk over free circuit parameters (chapter 5)."""

    parameters: Optional[Union[list[str], dict[str, Optional[tuple[float, float]]]]] = Field(
        None,
        description="Free circuit parameters by dotted name (e.g. pocv_a.pilot_ratio), as a list or as "
                    "name: [lower, upper]; a name without bounds takes Table 5.1's. Default: Table 5.1's "
                    "full set for the configuration (10 for configuration 1, 4 for 2).")
    loads: Optional[list[OptimizeLoad]] = Field(
        None, min_length=1, description="Loads of the objective with weights; default the case's load alone.")
    signal: Optional[SignalSpec] = Field(None, description="Command of every evaluation; default the case's signal.")
    method: Literal["mnm", "pso", "cmaes"] = Field(
        "mnm", description="mnm: globalised bounded Nelder-Mead with deterministic restarts (the thesis's); "
                           "pso: particle swarm; cmaes: BIPOP-CMA-ES (fastest on the 10-parameter problem, "
                           "docs/benchmarks.md).")
    seed: int = Field(0, ge=0, description="Seed of PSO's and CMA-ES's generators (MNM is deterministic).")
    max_evals: Optional[int] = Field(None, ge=1, le=10_000_000, description="Evaluation budget (simulations per load count once).")
    target_rms_jerk_m_s3: Optional[float] = Field(None, ge=0, description="Stop once the objective reaches this, m/s^3.")
    workers: WorkerCount = Field(-1, description="Worker processes; -1: every core. The result does not depend on it.")
    mnm: MnmOptions = Field(default_factory=MnmOptions)
    pso: PsoOptions = Field(default_factory=PsoOptions)
    cmaes: CmaesOptions = Field(default_factory=CmaesOptions)

    def free_parameters(self, circuit) -> dict[str, tuple[float, float]]:
        """The free parameters and their bounds for ``circuit``, checked.

        Raises
        ------
        ValueError
            A name that is not a numeric circuit parameter, inverted bounds,
            or bounds outside the parameter's physical range.
        """
        table = TABLE_5_1_BOUNDS[circuit.configuration]
        if self.parameters is None:
            chosen = dict(table)
        elif isinstance(self.parameters, list):
            chosen = {name: None for name in self.parameters}
        else:
            chosen = dict(self.parameters)
        if not chosen:
            raise ValueError("optimize.parameters: name at least one free parameter")
        resolved = {}
        for name, bounds in chosen.items():
            where = f"optimize.parameters.{name}"
            info = _circuit_field(circuit, name)
            if info is None:
                known = ", ".join(table)
                raise ValueError(f"{where}: not a numeric parameter of configuration {circuit.configuration}'s "
                                 f"circuit; valve parameters: {known} (or any numeric circuit field as section.field)")
            if bounds is None:
                if name not in table:
                    raise ValueError(f"{where}: Table 5.1 gives no bounds for it; give them as [lower, upper]")
                bounds = table[name]
            lower, upper = float(bounds[0]), float(bounds[1])
            if not lower < upper:
                raise ValueError(f"{where}: lower bound {lower:g} must be below upper bound {upper:g}")
            low_ok, high_ok, allowed = _physical_range(info)
            if not (low_ok(lower) and high_ok(upper)):
                raise ValueError(f"{where}: bounds [{lower:g}, {upper:g}] leave the physical range {allowed}")
            resolved[name] = (lower, upper)
        return resolved


def _circuit_field(circuit, name):
    """The pydantic field of a dotted circuit parameter, or None if there is no numeric one."""
    parts = name.split(".")
    model = circuit
    for part in parts[:-1]:
        model = getattr(model, part, None)
        if not isinstance(model, BaseModel):
            return None
    info = type(model).model_fields.get(parts[-1])
    if info is None or info.annotation not in (float, int):
        return None
    return info


def _physical_range(info):
    import annotated_types as at
    low, high, text_low, text_high = (lambda v: True), (lambda v: True), "-inf", "inf"
    for item in info.metadata:
        if isinstance(item, at.Gt):
            low, text_low = (lambda v, b=item.gt: v > b), f"({item.gt:g}"
        elif isinstance(item, at.Ge):
            low, text_low = (lambda v, b=item.ge: v >= b), f"[{item.ge:g}"
        elif isinstance(item, at.Lt):
            high, text_high = (lambda v, b=item.lt: v < b), f"{item.lt:g})"
        elif isinstance(item, at.Le):
            high, text_high = (lambda v, b=item.le: v <= b), f"{item.le:g}]"
    if not text_low.startswith(("(", "[")):
        text_low = "(-inf"
    if not text_high.endswith((")", "]")):
        text_high = "inf)"
    return low, high, f"{text_low}, {text_high}"


# --------------------------------------------------------------------------- identify
class IdentifyChirp(ChirpSignal):
    """The identification chirp (eqs. 6.10-6.11); defaults are the thesis's.

    ``amplitude_v`` and ``negative_amplitude_v`` are set per experiment
    from ``identify.amplitudes_v`` and ``identify.asymmetric``.
    """

    kind: Literal["chirp"] = Field("chirp", description="Always chirp.")


class AsymmetricChirp(Section):
    """The asymmetric chirp of section 6.2.1: different positive and negative half-waves."""

    amplitude_v: float = Field(2.68, gt=0, le=10, description="Positive half-wave amplitude, V (thesis 2.68).")
    negative_amplitude_v: float = Field(2.28, gt=0, le=10, description="Negative half-wave amplitude, V (thesis 2.28).")
    attached_mass_kg: Optional[float] = Field(
        None, ge=0, le=1e5, description="Load of this experiment, kg; default the case's load.attached_mass_kg.")


class MeasuredRecord(Section):
    """One measured experiment: a CSV or HDF5 file."""

    path: str = Field(description="CSV (header row of column names) or HDF5 (.h5/.hdf5) file, relative to the spec's folder.")
    name: Optional[str] = Field(None, description="Case name; default the file stem.")
    attached_mass_kg: Optional[float] = Field(None, ge=0, le=1e5, description="Load during the record, kg (for labels only).")
    amplitude_v: Optional[float] = Field(None, description="Chirp amplitude, V (for labels only).")


class MeasuredSpec(Section):
    """Rig records to identify instead of simulating; one file per case."""

    files: list[MeasuredRecord] = Field(min_length=1, description="The records, one per case.")
    time_column: str = Field("t", description="Column (CSV) or dataset (HDF5) of time, s.")
    input_column: str = Field("u", description="Column or dataset of the pump command, V.")
    output_column: str = Field("v", description="Column or dataset of the piston velocity, m/s.")
    hdf5_group: str = Field("/", description="HDF5 group holding the three datasets.")


class IdentifySpec(Section):
    """Chirp experiments, frequency responses, transfer-function fits and the plant family (chapter 6)."""

    loads_kg: list[float] = Field([0.0, 122.0, 245.0, 368.0], min_length=1, description="Attached masses of the grid, kg (thesis).")
    amplitudes_v: list[float] = Field([1.18, 2.68, 4.18], min_length=1, description="Symmetric chirp amplitudes of the grid, V (thesis).")
    asymmetric: Optional[AsymmetricChirp] = Field(
        default_factory=AsymmetricChirp, description="The extra asymmetric chirp; null to leave it out.")
    chirp: IdentifyChirp = Field(default_factory=IdentifyChirp, description="Chirp settings shared by every experiment.")
    measured: Optional[MeasuredSpec] = Field(None, description="Identify these records instead of simulating the grid.")
    window_lengths_s: Optional[list[float]] = Field(
        None, min_length=1,
        description="Window lengths of the composite estimate, s; default five from T/2 down to T/10 (T the record length).")
    overlap: float = Field(0.8, ge=0, lt=1, description="Overlap of successive windows, fraction (CIFER: 0.8).")
    grid_omega_min_rad_s: Optional[float] = Field(None, gt=0, description="Lowest frequency of the log grid, rad/s; default the chirp's omega_min.")
    grid_omega_max_rad_s: Optional[float] = Field(None, gt=0, description="Highest frequency of the log grid, rad/s; default the chirp's omega_max.")
    grid_points: int = Field(100, ge=10, le=5000, description="Points of the log frequency grid.")
    detrend: Literal["linear", "mean"] = Field("linear", description="What is removed from each window before the taper (linear: also a velocity drift).")
    band_rad_s: tuple[float, float] = Field((0.37, 7.5), description="Fit band, rad/s (thesis 0.37-7.5).")
    coherence_min: float = Field(0.6, ge=0, lt=1, description="Points of the band with lower coherence are left out of the fit (thesis 0.6).")
    numerator_order: int = Field(1, ge=0, le=6, description="Numerator order (TF1/TF2: 1).")
    denominator_order: int = Field(2, ge=1, le=8, description="Denominator order (TF1/TF2: 2); its leading coefficient is 1.")
    fit_delay: bool = Field(False, description="Also fit a pure delay e^(-s tau).")
    max_delay_s: float = Field(0.5, gt=0, le=10, description="Upper bound of the fitted delay, s.")
    max_cost: float = Field(100.0, gt=0, description="Flag a case whose cost J exceeds this (CIFER: <= 100 acceptable).")
    max_tic: float = Field(0.3, gt=0, le=1, description="Flag a case whose time-domain TIC exceeds this.")
    min_band_points: int = Field(10, ge=1, description="Flag a case with fewer coherent points than this in the band.")
    max_cramer_rao_percent: float = Field(20.0, gt=0, description="Flag a coefficient whose Cramer-Rao-style bound exceeds this % of it (CIFER: 20).")
    max_insensitivity_percent: float = Field(10.0, gt=0, description="Flag a coefficient whose insensitivity exceeds this % of it (CIFER: 10).")
    exclude_flagged: bool = Field(False, description="Leave flagged cases out of family/num and family/den (they stay under cases/).")
    workers: WorkerCount = Field(-1, description="Worker processes for the experiments; -1: every core.")

    @model_validator(mode="after")
    def _consistent(self):
        low, high = self.band_rad_s
        if not 0 < low < high:
            raise ValueError("identify.band_rad_s: need 0 < lower < upper")
        grid_low = self.grid_omega_min_rad_s or self.chirp.omega_min_rad_s
        grid_high = self.grid_omega_max_rad_s or self.chirp.omega_max_rad_s
        if not grid_low < grid_high:
            raise ValueError("identify: grid_omega_min_rad_s must be below grid_omega_max_rad_s")
        if self.numerator_order > self.denominator_order:
            raise ValueError("identify.numerator_order must not exceed denominator_order (a proper transfer function)")
        if self.window_lengths_s is not None and any(w <= 0 for w in self.window_lengths_s):
            raise ValueError("identify.window_lengths_s: every window length must be positive")
        if self.measured is None and self.window_lengths_s is not None and max(self.window_lengths_s) > self.chirp.duration_s:
            raise ValueError("identify.window_lengths_s: a window cannot be longer than the chirp's duration_s")
        if any(a <= 0 or a > 10 for a in self.amplitudes_v):
            raise ValueError("identify.amplitudes_v: each amplitude must lie in (0, 10] V")
        if any(m < 0 for m in self.loads_kg):
            raise ValueError("identify.loads_kg: masses must not be negative")
        return self

    def grid_rad_s(self):
        """The log frequency grid's (lowest, highest, points)."""
        return (self.grid_omega_min_rad_s or self.chirp.omega_min_rad_s,
                self.grid_omega_max_rad_s or self.chirp.omega_max_rad_s, self.grid_points)


# --------------------------------------------------------------------------- closed loop
class TransferFunctionSpec(Section):
    """A controller, prefilter or bound as gain, zeros and poles (the thesis's forms)."""

    gain: float = Field(description="k, in the output's units per the input's (controller: V per m/s).")
    zeros_rad_s: list[Annotated[float, Field(gt=0)]] = Field([], description="Real zeros at s = -z, rad/s.")
    poles_rad_s: list[Annotated[float, Field(gt=0)]] = Field([], description="Real poles at s = -p, rad/s.")
    complex_zeros: list[tuple[Annotated[float, Field(gt=0)], Annotated[float, Field(ge=0)]]] = Field(
        [], description="Complex zero pairs as [omega_n rad/s, zeta].")
    complex_poles: list[tuple[Annotated[float, Field(gt=0)], Annotated[float, Field(ge=0)]]] = Field(
        [], description="Complex pole pairs as [omega_n rad/s, zeta].")
    integrators: int = Field(0, ge=0, le=2, description="Poles at the origin.")
    form: Literal["time_constant", "zpk"] = Field(
        "time_constant",
        description="time_constant: k prod(s/z+1)/prod(s/p+1) (thesis controllers); "
                    "zpk: k prod(s+z)/prod(s+p) (thesis prefilters).")

    @model_validator(mode="after")
    def _proper(self):
        zeros = len(self.zeros_rad_s) + 2 * len(self.complex_zeros)
        poles = len(self.poles_rad_s) + 2 * len(self.complex_poles) + self.integrators
        if zeros > poles:
            raise ValueError(f"improper: {zeros} zeros and {poles} poles; a realisable filter has no more zeros than poles")
        if self.gain == 0:
            raise ValueError("gain must not be zero")
        return self

    def system(self):
        """The continuous transfer function (:class:`hydrosize.qft.zpk.Zpk`)."""
        from hydrosize.closedloop.controller import from_spec
        return from_spec(self.gain, self.zeros_rad_s, self.poles_rad_s, self.integrators, self.form,
                         self.complex_zeros, self.complex_poles)


def _thesis_tracking_lower():
    # Eq. 6.17's product, which is the lower bound (model-notes.md: the printed names are swapped).
    return TransferFunctionSpec(gain=1.0, poles_rad_s=[15, 3, 4, 5, 60, 20000])


def _thesis_tracking_upper():
    # Eq. 6.16: 1/(s^2/30 + 10.95 s/30 + 1), a pair at omega_n = sqrt(30), zeta = 10.95/(2 sqrt(30)).
    return TransferFunctionSpec(gain=1.0, complex_poles=[(30 ** 0.5, 10.95 / (2 * 30 ** 0.5))])


class ClosedLoopSpec(Section):
    """The controller and prefilter on the nonlinear circuit (sections 6.3, 6.6)."""

    controller: Optional[TransferFunctionSpec] = Field(
        None, description="C(s), V per m/s of error. Without it (and without qft_artefact) the controller comes "
                          "from --qft or, in the pipeline, from the qft-design stage.")
    prefilter: Optional[TransferFunctionSpec] = Field(None, description="F(s) on the reference; default 1.")
    qft_artefact: Optional[str] = Field(
        None, description="Take C(s) and F(s) from this qft.h5 (hydrosize qft-design), relative to the spec's "
                          "folder, instead of controller/prefilter.")
    sample_rate_hz: float = Field(1000.0, gt=0, le=1e5, description="Controller sample rate, Hz.")
    discretisation: Literal["tustin", "zoh"] = Field("tustin", description="How C(s) and F(s) become C(z), F(z).")
    prewarp_rad_s: Optional[float] = Field(None, gt=0, description="Tustin's match frequency, rad/s; default none.")
    saturation_v: float = Field(10.0, gt=0, le=10, description="Pump command limit, +/- V.")
    dead_zone_compensation_v: Optional[float] = Field(
        None, ge=0, le=10,
        description="Added as sign(u)*value to the controller output (section 6.4: 1.82 V); default the "
                    "pump's input_dead_band_v.")
    anti_windup: bool = Field(True, description="Hold the controller state while saturated and the error pushes further.")
    references_m_s: list[float] = Field([0.03, -0.03, 0.045, -0.045], min_length=1,
                                        description="Reference velocity steps, m/s (negative: retraction).")
    loads_kg: list[Annotated[float, Field(ge=0, le=1e5)]] = Field([0, 41, 122, 245, 368], min_length=1,
                                                                   description="Attached masses, kg.")
    step_time_s: float = Field(0.2, ge=0, le=100, description="Time of the reference step, s.")
    duration_s: float = Field(4.0, gt=0, le=3600, description="Length of each run, s.")
    settling_band: float = Field(0.02, gt=0, lt=1, description="Settling band, fraction of the step.")
    tracking_lower: Optional[TransferFunctionSpec] = Field(
        default_factory=_thesis_tracking_lower, description="T_L(s): the response's lower bound (eq. 6.17).")
    tracking_upper: Optional[TransferFunctionSpec] = Field(
        default_factory=_thesis_tracking_upper, description="T_U(s): the response's upper bound (eq. 6.16).")
    workers: WorkerCount = Field(-1, description="Worker processes; -1: every core.")

    @model_validator(mode="after")
    def _checks(self):
        if self.qft_artefact is not None and (self.controller is not None or self.prefilter is not None):
            raise ValueError("closed_loop: give either qft_artefact or controller/prefilter, not both")
        if any(r == 0 for r in self.references_m_s):
            raise ValueError("closed_loop.references_m_s: every reference step must be non-zero")
        if self.step_time_s >= self.duration_s:
            raise ValueError("closed_loop.step_time_s must come before the end of the run (duration_s)")
        return self


class CaseSpec(Section):
    """One case: a circuit, its load, a command signal and how to simulate it."""

    schema_version: Literal[1] = Field(SCHEMA_VERSION, description="Version of this spec format.")
    name: Optional[str] = Field(None, description="Case name; default the file stem.")
    description: Optional[str] = Field(None, description="Free text.")
    circuit: CircuitSpec
    load: LoadSpec = Field(default_factory=LoadSpec)
    initial: InitialSpec = Field(default_factory=InitialSpec)
    signal: SignalSpec = Field(default_factory=lambda: MultistepSignal(kind="multistep"))
    solver: SolverSpec = Field(default_factory=SolverSpec)
    metrics: MetricsSpec = Field(default_factory=MetricsSpec)
    output: OutputSpec = Field(default_factory=OutputSpec)
    optimize: Optional[OptimizeSpec] = Field(None, description="Valve sizing by RMS-jerk minimisation (hydrosize optimize).")
    identify: Optional[IdentifySpec] = Field(None, description="Chirp identification of the plant family (hydrosize identify).")
    qft: Optional[QftSpec] = Field(None, description="QFT controller design (hydrosize qft-design, docs/qft.md).")
    closed_loop: Optional[ClosedLoopSpec] = Field(None, description="The controller on the nonlinear circuit (hydrosize closed-loop).")

    @property
    def method(self) -> str:
        """The integration method in force (the solver's, or the configuration's default)."""
        return self.solver.method or DEFAULT_METHOD[self.circuit.configuration]

    @property
    def rtol(self) -> Optional[float]:
        """The substepping method's tolerance in force (the solver's, or the default; None for rk4)."""
        if self.method not in SUBSTEPPING_METHODS:
            return None
        return self.solver.rtol or DEFAULT_RTOL[self.method][self.circuit.configuration]

    @property
    def step_s(self) -> float:
        """The integration step in force, s (the solver's, or the method's default for the configuration)."""
        if self.solver.step_s:
            return self.solver.step_s
        default = DEFAULT_STEP_S[self.method][self.circuit.configuration]
        if self.method in SUBSTEPPING_METHODS:
            # A whole number of steps per output sample, none longer than the default.
            period = 1.0 / self.solver.output_rate_hz
            return period / math.ceil(period / default * (1.0 - 1e-9))
        return default

    @property
    def record_every(self) -> int:
        """Steps per output sample."""
        return int(round(1.0 / (self.solver.output_rate_hz * self.step_s)))

    @model_validator(mode="after")
    def _cross_checks(self):
        ratio = 1.0 / (self.solver.output_rate_hz * self.step_s)
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ValueError(
                f"solver: 1/output_rate_hz must be a whole number of steps of {self.step_s:g} s "
                f"(now {ratio:.6g})")
        half = 0.5 * self.circuit.actuator.stroke_m
        if abs(self.initial.position_m) > half:
            raise ValueError(f"initial.position_m must lie within the stroke, |x| <= {half:g} m")
        nyquist = 0.5 * self.solver.output_rate_hz
        if self.metrics.jerk_filter == "butterworth" and self.metrics.jerk_cutoff_hz >= nyquist:
            raise ValueError(f"metrics.jerk_cutoff_hz must be below half of solver.output_rate_hz ({nyquist:g} Hz)")
        if self.optimize is not None:
            self.optimize.free_parameters(self.circuit)
        if self.closed_loop is not None:
            steps = 1.0 / (self.closed_loop.sample_rate_hz * self.step_s)
            if steps < 1 - 1e-9 or abs(steps - round(steps)) > 1e-6 * steps:
                raise ValueError(f"closed_loop.sample_rate_hz: the sample period must be a whole number of "
                                 f"integration steps of {self.step_s:g} s (now {steps:.6g})")
        return self

    def to_yaml(self) -> str:
        """The resolved spec (every default filled in) as YAML text."""
        return yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False)


# --------------------------------------------------------------------------- loading
class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, reading ``1e5`` as a float as an engineer means it
    (YAML 1.1 only takes ``1.0e+5``)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"""),
    list("-+0123456789"),
)


def _format_location(loc) -> str:
    # Discriminated unions put the tag (1, 2, 'chirp', ...) in the path; drop it.
    parts = []
    for i, part in enumerate(loc):
        if isinstance(part, int) and i > 0 and loc[i - 1] in ("circuit",):
            continue
        if isinstance(part, str) and i > 0 and loc[i - 1] == "signal" and part in {
                "step", "square", "multistep", "chirp", "csv"}:
            continue
        parts.append(f"[{part}]" if isinstance(part, int) else part)
    return ".".join(parts).replace(".[", "[") or "(top level)"


def _allowed_keys(loc) -> list[str]:
    """Field names allowed at the mapping that holds ``loc[-1]``."""
    model = CaseSpec
    for part in loc[:-1]:
        field = model.model_fields.get(part) if isinstance(part, str) else None
        if field is None:
            if part in (1, 2):
                model = PocvCircuitSpec if part == 1 else CbvCircuitSpec
                continue
            tags = {"step": StepSignal, "square": SquareSignal, "multistep": MultistepSignal,
                    "chirp": ChirpSignal, "csv": CsvSignal}
            if part in tags:
                model = tags[part]
                continue
            return []
        annotation = field.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            model = annotation
        else:
            model = None
            for candidate in getattr(annotation, "__args__", ()):
                if isinstance(candidate, type) and issubclass(candidate, BaseModel):
                    model = candidate
            if model is None:
                return []
    return list(model.model_fields)


def format_validation_error(error: ValidationError, source: str) -> str:
    """One readable line per problem, naming the field path and what is allowed."""
    lines = []
    for item in error.errors():
        loc = item["loc"]
        where = _format_location(loc)
        if item["type"] == "extra_forbidden":
            allowed = ", ".join(_allowed_keys(loc))
            lines.append(f"{where}: unknown key; allowed here: {allowed}")
        elif item["type"] == "missing":
            lines.append(f"{where}: required field is missing")
        else:
            message = item["msg"].removeprefix("Value error, ")
            got = item.get("input")
            shown = "" if isinstance(got, (dict, list)) or got is None else f" (got {got!r})"
            # Whole-spec checks name their own fields.
            lines.append(f"{message}{shown}" if not loc else f"{where}: {message}{shown}")
    return f"{source}: invalid spec\n  " + "\n  ".join(lines)


def parse_yaml_text(text: str, source: str) -> dict:
    """Parse YAML text into a mapping, raising :class:`SpecError` if it is not one."""
    try:
        data = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise SpecError(f"{source}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(data, dict):
        raise SpecError(f"{source}: a spec must be a YAML mapping of sections (circuit, load, signal, ...)")
    return data


def load_case(path) -> "LoadedCase":
    """Read and validate a case spec file.

    Raises
    ------
    SpecError
        The file is missing, is not YAML, or does not validate; the message
        names the file, the field and what is allowed.
    """
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: spec file not found")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(f"{path}: cannot read spec file ({exc})") from None
    data = parse_yaml_text(text, str(path))
    try:
        spec = CaseSpec.model_validate(data)
    except ValidationError as exc:
        raise SpecError(format_validation_error(exc, str(path))) from None
    return LoadedCase(spec=spec, path=path)


class LoadedCase:
    """A validated spec together with the file it came from (for relative paths)."""

    def __init__(self, spec: CaseSpec, path: Optional[Path] = None):
        self.spec = spec
        self.path = path

    @property
    def name(self) -> str:
        if self.spec.name:
            return self.spec.name
        return self.path.stem if self.path else "case"

    @property
    def base_dir(self) -> Path:
        return self.path.parent if self.path else Path.cwd()

    def output_dir(self) -> Path:
        if self.spec.output.directory:
            return Path(self.spec.output.directory)
        return Path("runs") / self.name


def case_json_schema() -> dict:
    """JSON schema of the case spec, for editors' YAML completion."""
    schema = CaseSpec.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "hydrosize case spec"
    return schema
