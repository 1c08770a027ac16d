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

import re
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

import yaml
from pydantic import (BaseModel, ConfigDict, Field, ValidationError, field_validator,
                      model_validator)

from hydrosize.errors import SpecError
from hydrosize.qft.spec import QftSpec

SCHEMA_VERSION = 1


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


# --------------------------------------------------------------------------- circuit
class ActuatorSpec(_Section):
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


class FluidSpec(_Section):
    """Hydraulic oil."""

    bulk_modulus_pa: float = Field(1.2e9, gt=1e7, le=1e10, description="Oil bulk modulus K_oil, Pa (constants list).")
    density_kg_m3: float = Field(860.0, gt=100, le=2000, description="Oil density rho, kg/m^3 (constants list).")
    cavitation_pressure_pa: float = Field(-0.9e5, ge=-1.01325e5, le=0, description="Gauge pressure at which the oil's stiffness has fallen to 0.1 %, Pa (docs/model.md).")
    cavitation_knee_pa: float = Field(0.5e5, gt=0, le=1e6, description="Pressure band above cavitation_pressure_pa over which stiffness falls, Pa.")


class PumpSpec(_Section):
    """Variable-displacement pump behind a first-order lag (eq. 6.7)."""

    flow_gain_m3_s_per_v: float = Field(105e-6, gt=0, le=1e-2, description="k_pmp, pump flow per volt, m^3/s/V (Table 4.2).")
    time_constant_s: float = Field(0.03, gt=0, le=10, description="Swash-plate lag tau_p, s (not given in the thesis; docs/model.md).")
    input_dead_band_v: float = Field(0.0, ge=0, le=10, description="Dead band before the pump, V (experiments: 1.82 V; 0 = off).")
    leakage_m3_s_per_pa: float = Field(1e-12, ge=0, le=1e-9, description="Cross-port internal leakage, m^3/s/Pa (docs/model.md).")


class LinesSpec(_Section):
    """Pump-to-actuator lines (eq. 3.11, eqs. 3.15-3.16)."""

    volume_a_m3: float = Field(1.3e-4, gt=0, le=0.1, description="Line volume pump port a to actuator side A (V_03), m^3: 1 m of 1/2 in hose.")
    volume_b_m3: float = Field(1.3e-4, gt=0, le=0.1, description="Line volume pump port b to actuator side B (V_04), m^3.")
    viscous_coefficient_pa_s_per_m3: float = Field(8.6e7, ge=0, le=1e12, description="C_Tv of eq. 3.11, Pa s/m^3 (Hagen-Poiseuille, 2 m of 1/2 in hose).")
    drag_coefficient_pa_s2_per_m6: float = Field(5.3e10, ge=0, le=1e15, description="C_Tl of eq. 3.11, Pa s^2/m^6 (two fittings).")


class FrictionSpec(_Section):
    """Stribeck/Coulomb/viscous friction (eqs. 3.5-3.6)."""

    viscous_n_s_per_m: float = Field(2000.0, ge=0, le=1e7, description="f_v, N s/m (Table 4.2).")
    coulomb_pressure_coefficient_n_per_pa: float = Field(1e-6, ge=0, le=1e-2, description="f_c, N/Pa (Table 4.2).")
    preload_n: float = Field(250.0, ge=0, le=1e6, description="f_c0, seal preload force, N (Table 4.2).")
    breakaway_ratio: float = Field(1.5, ge=1, le=10, description="k_br, breakaway over Coulomb force, - (docs/model.md).")
    stribeck_coefficient_s_per_m: float = Field(100.0, ge=0, le=1e5, description="c_va, Stribeck decay, s/m (docs/model.md).")
    regularisation_velocity_m_s: float = Field(1e-3, gt=0, le=1, description="v_reg of sign(v) ~ v/sqrt(v^2 + v_reg^2), m/s.")


class EndStopSpec(_Section):
    """Cylinder end stops at x = +/- stroke/2."""

    stiffness_n_per_m: float = Field(1e9, gt=0, le=1e12, description="Contact stiffness, N/m.")
    damping_n_s_per_m: float = Field(2e5, ge=0, le=1e9, description="Contact damping, N s/m.")


class ReliefSpec(_Section):
    """Pressure-relief valves on both pump-side nodes, venting to charge."""

    setting_pa: float = Field(21e6, gt=0, le=1e8, description="Cracking pressure, Pa (docs/model.md).")
    override_pa: float = Field(2e6, gt=0, le=1e8, description="Pressure rise from cracking to full opening, Pa.")
    max_area_m2: float = Field(20e-6, gt=0, le=1e-2, description="Full-open area, m^2.")


class OrificeSpec(_Section):
    """Regularisation shared by every orifice."""

    discharge_coefficient: float = Field(0.61, gt=0, le=1, description="C_d, - (constants list).")
    transition_pressure_pa: float = Field(1e4, gt=0, le=1e6, description="Laminar/turbulent transition dp_tr, Pa (docs/model.md).")


class PocvSpec(_Section):
    """Pilot-operated check valve (eqs. 3.7-3.10). Defaults: section 5.2, before optimisation."""

    pilot_ratio: float = Field(3.0, gt=0, le=50, description="K_pilot, - (baseline 3; Table 5.1 searches 1-5).")
    cracking_pressure_pa: float = Field(2.0e5, ge=0, le=1e8, description="p_cr, Pa (baseline 2e5).")
    full_open_pressure_pa: float = Field(7.28e5, gt=0, le=1e8, description="p_max, Pa (p_cr + A_max/k with the constants list's k).")
    max_area_m2: float = Field(0.44e-4, gt=0, le=1e-2, description="A_max, m^2 (44 mm^2, section 5.2).")
    area_gain_m2_per_pa: float = Field(8.33e-11, gt=0, le=1e-6, description="k, m^2/Pa (constants list).")

    @model_validator(mode="after")
    def _full_open_above_cracking(self):
        if self.full_open_pressure_pa <= self.cracking_pressure_pa:
            raise ValueError("full_open_pressure_pa must exceed cracking_pressure_pa")
        return self


_CBV_SIDE_DEFAULTS = {
    "cbv_a": {"screw_turns": 2.0, "area_gain_m2_per_pa": 3.4878e-11},
    "cbv_b": {"screw_turns": 1.5, "area_gain_m2_per_pa": 4.296e-11},
}


class CbvSpec(_Section):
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


class _CircuitCommon(_Section):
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
class LoadSpec(_Section):
    """External load on the piston (positive opposes extension)."""

    attached_mass_kg: float = Field(245.0, ge=0, le=1e5, description="Attached mass M, kg (thesis: 0-368).")
    law: Literal["position_spring", "constant", "none"] = Field(
        "position_spring",
        description="position_spring: F_L = c_m M (x - x_c), the swinging arm (Table 4.2); "
                    "constant: F_L = force_n; none: F_L = 0.")
    coefficient_n_per_kg_m: float = Field(95.3, ge=0, le=1e6, description="c_m, N/(kg m) (Table 4.2).")
    centre_position_m: float = Field(0.0, description="x_c, position where the arm hangs vertically, m from mid-stroke.")
    force_n: float = Field(0.0, ge=-1e7, le=1e7, description="Load for law 'constant', N.")


class InitialSpec(_Section):
    """Initial condition: at rest."""

    position_m: float = Field(0.0, description="Initial piston position from mid-stroke, m.")
    pressures: Literal["equilibrium", "charge"] = Field(
        "equilibrium",
        description="equilibrium: chamber pressures balance the load at rest, the lower one at "
                    "charge pressure; charge: every node at charge pressure.")


# --------------------------------------------------------------------------- signals
class _SignalCommon(_Section):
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
# Default steps: the largest that pass the convergence test of
# tests/test_integrator.py on the shipped cases (docs/benchmarks.md).
DEFAULT_STEP_S = {1: 1e-4, 2: 2e-5}


class SolverSpec(_Section):
    """Fixed-step RK4 integration."""

    step_s: Optional[float] = Field(
        None, gt=0, le=0.01,
        description="Integration step, s; default 1e-4 for configuration 1, 2e-5 for configuration 2.")
    output_rate_hz: float = Field(1000.0, gt=0, le=1e6, description="Rate of the saved series and of the jerk, Hz.")


class MetricsSpec(_Section):
    """How jerk and quadrants are computed from the run."""

    jerk_filter: Literal["butterworth", "none"] = Field(
        "butterworth", description="Zero-phase low-pass on acceleration before differentiating.")
    jerk_cutoff_hz: float = Field(50.0, gt=0, description="Low-pass cut-off, Hz (below half the output rate).")
    jerk_filter_order: int = Field(2, ge=1, le=8, description="Butterworth order.")
    rest_velocity_m_s: float = Field(2e-3, ge=0, le=1, description="Below this speed the quadrant is 0 (at rest), m/s.")


class OutputSpec(_Section):
    """Where artefacts go."""

    directory: Optional[str] = Field(
        None, description="Folder for the artefacts; default runs/<spec file stem>, relative to the working folder.")


class CaseSpec(_Section):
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
    qft: Optional[QftSpec] = Field(None, description="QFT controller design (hydrosize qft-design, docs/qft.md).")

    @property
    def step_s(self) -> float:
        """The integration step in force, s (the solver's, or the configuration's default)."""
        return self.solver.step_s or DEFAULT_STEP_S[self.circuit.configuration]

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
            lines.append(f"{where}: {message}{shown}")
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
