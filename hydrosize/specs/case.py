"""The case spec: one YAML file, one case; every stage reads its own section."""
from __future__ import annotations

import math
from typing import Annotated, Literal, Optional

import yaml
from pydantic import AfterValidator, Field, model_validator

from hydrosize.specs.parameter_sets import DEFAULT_PARAMETER_SET, PARAMETER_SETS, apply_parameter_set
from hydrosize.specs.base import Section, unfit_for_a_path
from hydrosize.specs.calibrate import CalibrateSpec
from hydrosize.specs.circuit import CbvCircuitSpec, CircuitSpec, InitialSpec, LoadSpec, PocvCircuitSpec
from hydrosize.specs.closed_loop import ClosedLoopSpec
from hydrosize.specs.verify import VerifySpec
from hydrosize.specs.codesign import CodesignSpec
from hydrosize.specs.identify import IdentifySpec
from hydrosize.specs.optimize import OptimizeSpec
from hydrosize.specs.qft import QftSpec
from hydrosize.specs.signal import MultistepSignal, SignalSpec, check_rates
from hydrosize.specs.solver import (DEFAULT_METHOD, DEFAULT_RTOL, DEFAULT_STEP_S, SUBSTEPPING_METHODS,
                                    MetricsSpec, OutputSpec, SolverSpec)

__all__ = ["SCHEMA_VERSION", "add_section", "CaseSpec", "check_case_name"]

SCHEMA_VERSION = 1

# The fields of each configuration's circuit: a parameter set fills only the valves a circuit has.
_CIRCUIT_FIELDS = {spec.model_fields["configuration"].annotation.__args__[0]: set(spec.model_fields)
                   for spec in (PocvCircuitSpec, CbvCircuitSpec)}


def check_case_name(name: str) -> str:
    """A case name: one folder name under ``runs/``, so no path separator, no ``.`` or ``..``
    (each would put the artefacts elsewhere) and nothing a path cannot hold (NUL ends one).

    Parameters
    ----------
    name : str
        The case name given.

    Raises
    ------
    ValueError
        Blank, blanks around it, ``.`` or ``..``, a ``/`` or ``\\``, a control or invisible
        formatting character (a bidi override) or a lone surrogate.
    """
    if name.strip() in ("", ".", "..") or name != name.strip() or "/" in name or "\\" in name \
            or unfit_for_a_path(name):
        raise ValueError("not a folder name under runs/: give letters, digits and punctuation, "
                         "no '/' or '\\', no control or invisible formatting characters, not blank, no blanks "
                         "around it, not '.' or '..'")
    return name


CaseName = Annotated[str, AfterValidator(check_case_name)]


class CaseSpec(Section):
    """One case: a circuit, its load, a command signal and how to simulate it."""

    schema_version: Literal[1] = Field(SCHEMA_VERSION, description="Version of this spec format.")
    name: Optional[CaseName] = Field(
        None, description="Case name, the folder of its artefacts under runs/: letters, digits and "
                          "punctuation, no path separator, not . or ..; default the file stem.")
    description: Optional[str] = Field(None, description="Free text.")
    parameter_set: Literal[tuple(PARAMETER_SETS)] = Field(
        DEFAULT_PARAMETER_SET, frozen=True,
        description="The values the thesis never prints (pump lag, line volumes, leakage, arm weight, ...), "
                    "as a named set (hydrosize/specs/parameter_sets.py, docs/model.md); the spec's own "
                    "values win over the set's.")
    circuit: Optional[CircuitSpec] = Field(
        None, description="The circuit. Every stage that simulates needs it (simulate, calibrate, optimize, identify "
                          "on the model, closed-loop, operating-map); a spec with only identify.measured or qft need not give it.")
    load: LoadSpec = Field(default_factory=LoadSpec)
    initial: InitialSpec = Field(default_factory=InitialSpec)
    signal: SignalSpec = Field(default_factory=lambda: MultistepSignal(kind="multistep"))
    solver: SolverSpec = Field(default_factory=SolverSpec)
    metrics: MetricsSpec = Field(default_factory=MetricsSpec)
    output: OutputSpec = Field(default_factory=OutputSpec)
    calibrate: Optional[CalibrateSpec] = Field(None, description="Circuit parameters fitted to rig records (hydrosize calibrate, docs/calibrate.md).")
    optimize: Optional[OptimizeSpec] = Field(None, description="Valve sizing by RMS-jerk minimisation (hydrosize optimize).")
    identify: Optional[IdentifySpec] = Field(None, description="Chirp identification of the plant family (hydrosize identify).")
    qft: Optional[QftSpec] = Field(None, description="QFT controller design (hydrosize qft-design, docs/qft.md).")
    closed_loop: Optional[ClosedLoopSpec] = Field(None, description="The controller on the nonlinear circuit (hydrosize closed-loop).")
    verify: Optional[VerifySpec] = Field(None, description="The closed loop over loads x speeds x directions, passed or failed against the envelope (hydrosize verify, docs/verify.md); the loop's settings come from closed_loop.")
    codesign: Optional[CodesignSpec] = Field(None, description="The valves and a controller per direction designed together, against the sequential chain (hydrosize codesign, docs/codesign.md); needs optimize, identify, qft, closed_loop and verify.")

    @property
    def configuration(self) -> int:
        """The circuit's configuration (1 where the spec gives no circuit: the solver's defaults then)."""
        return self.circuit.configuration if self.circuit is not None else 1

    @property
    def method(self) -> str:
        """The integration method in force (the solver's, or the configuration's default:
        TR-BDF2 for a configuration 1 circuit with a dynamic valve, whose poppet-chamber
        modes are oscillatory, where RKC's stability reaches along the real axis only)."""
        if self.solver.method:
            return self.solver.method
        if self.configuration == 1 and self.has_dynamic_valves:
            return "trbdf2"
        return DEFAULT_METHOD[self.configuration]

    @property
    def has_dynamic_valves(self) -> bool:
        """Whether any valve of the circuit has ``dynamics.model`` other than static."""
        valves = [getattr(self.circuit, name, None) for name in ("pocv_a", "pocv_b", "cbv_a", "cbv_b")]
        return any(v is not None and v.dynamics.model != "static" for v in valves)

    @property
    def rtol(self) -> Optional[float]:
        """The substepping method's tolerance in force (the solver's, or the default; None for rk4)."""
        if self.method not in SUBSTEPPING_METHODS:
            return None
        return self.solver.rtol or DEFAULT_RTOL[self.method][self.configuration]

    @property
    def step_s(self) -> float:
        """The integration step in force, s (the solver's, or the method's default for the configuration)."""
        if self.solver.step_s:
            return self.solver.step_s
        default = DEFAULT_STEP_S[self.method][self.configuration]
        if self.method in SUBSTEPPING_METHODS:
            # A whole number of steps per output sample, none longer than the default.
            period = 1.0 / self.solver.output_rate_hz
            return period / math.ceil(period / default * (1.0 - 1e-9))
        return default

    @property
    def record_every(self) -> int:
        """Steps per output sample."""
        return int(round(1.0 / (self.solver.output_rate_hz * self.step_s)))

    @model_validator(mode="before")
    @classmethod
    def _fill_parameter_set(cls, data):
        return apply_parameter_set(data, _CIRCUIT_FIELDS) if isinstance(data, dict) else data

    @model_validator(mode="after")
    def _cross_checks(self):
        ratio = 1.0 / (self.solver.output_rate_hz * self.step_s)
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ValueError(
                f"solver: 1/output_rate_hz must be a whole number of steps of {self.step_s:g} s "
                f"(now {ratio:.6g})")
        if self.circuit is None:
            simulating = [name for name, present in (
                ("calibrate", self.calibrate is not None), ("optimize", self.optimize is not None),
                ("identify (on the model; identify.measured needs none)",
                 self.identify is not None and self.identify.measured is None),
                ("closed_loop", self.closed_loop is not None)) if present]
            if simulating:
                raise ValueError(f"circuit: missing; the {', '.join(simulating)} section"
                                 f"{'s simulate' if len(simulating) > 1 else ' simulates'} the circuit and "
                                 f"need{'' if len(simulating) > 1 else 's'} it")
            return self
        half = 0.5 * self.circuit.actuator.stroke_m
        if abs(self.initial.position_m) > half:
            raise ValueError(f"initial.position_m must lie within the stroke, |x| <= {half:g} m")
        check_rates(self.signal, "signal", self.solver.output_rate_hz)
        if self.identify is not None and self.identify.measured is None:
            check_rates(self.identify.chirp, "identify.chirp", self.solver.output_rate_hz)
        nyquist = 0.5 * self.solver.output_rate_hz
        if self.metrics.jerk_filter == "butterworth" and self.metrics.jerk_cutoff_hz >= nyquist:
            raise ValueError(f"metrics.jerk_cutoff_hz must be below half of solver.output_rate_hz ({nyquist:g} Hz)")
        if self.calibrate is not None:
            self.calibrate.check(self)
        if self.optimize is not None:
            self.optimize.free_parameters(self)
        if self.closed_loop is not None:
            steps = 1.0 / (self.closed_loop.sample_rate_hz * self.step_s)
            if steps < 1 - 1e-9 or abs(steps - round(steps)) > 1e-6 * steps:
                raise ValueError(f"closed_loop.sample_rate_hz: the sample period must be a whole number of "
                                 f"integration steps of {self.step_s:g} s (now {steps:.6g})")
        return self

    def to_yaml(self) -> str:
        """The resolved spec (every default filled in) as YAML text."""
        return yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False)




def add_section(name: str, section_type, description: str) -> None:
    """Give the case spec an optional section ``name`` of ``section_type`` (a stage's, declared in
    its registry entry: :attr:`hydrosize.entries.Stage.section_type`); the spec is rebuilt.

    Parameters
    ----------
    name : str
        The section's key in the case spec.
    section_type : type
        The section's pydantic model (the field is ``Optional[section_type]``, default None).
    description : str
        The field's description (the JSON schema's).

    Raises
    ------
    ValueError
        ``name`` is a field of the case spec already, with another type.
    """
    from pydantic.fields import FieldInfo

    # pydantic keeps a model's fields in __pydantic_fields__ (model_fields reads it) from 2.10 on.
    fields = getattr(CaseSpec, "__pydantic_fields__", None) or CaseSpec.model_fields
    if name in fields:
        if fields[name].annotation != Optional[section_type]:
            raise ValueError(f"section {name!r}: the case spec has it already, as {fields[name].annotation}")
        return
    fields[name] = FieldInfo.from_annotated_attribute(Optional[section_type], Field(None, description=description))
    CaseSpec.model_rebuild(force=True)
