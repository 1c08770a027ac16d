"""The case's circuit stepped from outside: what the FMU's ``doStep`` runs.

A :class:`CoSimulation` is one run of the case's own integrator (its method,
step and tolerance), carried on by :meth:`CoSimulation.advance` over any whole
number of the case's steps with the command and rod force a co-simulation
master gives. The kernel reads the command at the ends of its steps only and
no step crosses a point of its grid, so a run advanced a communication step
at a time is the run ``simulate`` makes of the same command, bit for bit
where the command is given at every step (``tests/test_fmu.py``).

The master gives the command ``u`` at the start of each communication step
and, if it can, its rate ``u_rate`` over the step: the command is then
linear across the step (FMI's input derivatives, which the pythonfmu wrapper
does not take, as an input of its own); at ``u_rate`` 0 it is held, FMI's
default. The rod force ``F_ext`` is held over the step.

>>> from hydrosize import load_case
>>> run = CoSimulation(load_case("configs/pocv_high_load.yaml").spec)
>>> run.start(0.0)
>>> run.advance(0.0, 0.01, 1.0, 0.0, 0.0)
>>> round(run.time_s, 6), bool(run.outputs()["v"] > 0)
(0.01, True)
"""
from __future__ import annotations

import copy
import math
import typing

import numpy as np

from hydrosize.circuits import layout as L
from hydrosize.circuits.parameters import initial_state, parameter_vector
from hydrosize.circuits.rhs import circuit_rhs
from hydrosize.sim.implicit import C_U_K0
from hydrosize.sim.integrate import METHODS, POS_ROW, POS_STEP, POS_UNTIL_RECORD, STATUS_OK, advance_run, start_run
from hydrosize.simulation.run import VALVES, divergence
from hydrosize.specs.params import with_values

__all__ = ["CoSimulation", "INPUTS", "OUTPUTS", "PARAMETER_SECTIONS", "choices", "interface", "number_info",
           "output_names", "parameter_paths"]

#: The inputs: name -> (unit, description).
INPUTS = {
    "u": ("V", "pump command, held over the communication step unless u_rate is given"),
    "u_rate": ("V/s", "rate of the pump command over the communication step (0: the command is held)"),
    "F_ext": ("N", "force on the rod besides the case's load law, positive against extension (as F_load)"),
}

#: The outputs: name -> (unit, description, auxiliary index or None, state index or None).
OUTPUTS = {
    "x": ("m", "piston position from mid-stroke, positive extended", None, L.X),
    "v": ("m/s", "piston velocity", None, L.V),
    "a": ("m/s^2", "piston acceleration", L.ACCELERATION, None),
    "p_A": ("Pa", "cap-side chamber pressure (gauge)", None, L.P_A),
    "p_B": ("Pa", "rod-side chamber pressure (gauge)", None, L.P_B),
    "p_a": ("Pa", "pump port a pressure (gauge)", L.P_PORT_A, None),
    "p_b": ("Pa", "pump port b pressure (gauge)", L.P_PORT_B, None),
    "Q_pump": ("m^3/s", "net flow out of pump port a", L.Q_PORT_A, None),
    "Q_charge": ("m^3/s", "net flow drawn from the charge circuit", L.Q_CHARGE, None),
    "F_load": ("N", "load on the rod (the load law and F_ext), positive against extension", L.LOAD, None),
}

#: The spec sections whose number fields are the FMU's parameters.
PARAMETER_SECTIONS = ("circuit", "load", "initial")


def choices(model, name: str) -> tuple:
    """The values a choice field (a ``Literal`` of strings) of a spec model allows; () for any other field.

    Parameters
    ----------
    model : pydantic.BaseModel
        The spec section or subsection.
    name : str
        The field's name.
    """
    annotation = type(model).model_fields[name].annotation
    arguments = typing.get_args(annotation) if typing.get_origin(annotation) is typing.Literal else ()
    return arguments if arguments and all(isinstance(a, str) for a in arguments) else ()


def number_info(model, name: str):
    """The field ``name`` of a spec model if it holds a number now (a float or int field, or an
    optional one that is set: ``circuit.pump.displacement_m3_per_rev``), else None.

    Parameters
    ----------
    model : pydantic.BaseModel
        The spec section or subsection.
    name : str
        The field's name.
    """
    info = type(model).model_fields[name]
    numbers = (float, int, typing.Optional[float], typing.Optional[int])
    value = getattr(model, name)
    return info if info.annotation in numbers and type(value) in (float, int) else None


def _paths(model, prefix: str) -> list:
    from pydantic import BaseModel

    paths = []
    for name in type(model).model_fields:
        value = getattr(model, name)
        path = f"{prefix}.{name}"
        if isinstance(value, BaseModel):
            paths.extend(_paths(value, path))
        elif choices(model, name) or number_info(model, name) is not None:
            paths.append(path)
    return paths


def parameter_paths(spec) -> list:
    """The paths of the case's values an FMU of it takes as parameters: every number field and
    every choice (``load.law``, ``circuit.pocv_a.dynamics.model``) of :data:`PARAMETER_SECTIONS`
    that the case's circuit uses (not the other configuration's valves, nor
    ``circuit.configuration``, which chooses the circuit).

    Parameters
    ----------
    spec : CaseSpec
        The case.
    """
    paths = []
    for section in PARAMETER_SECTIONS:
        for path in _paths(getattr(spec, section), section):
            if path == "circuit.configuration":
                continue
            if spec.circuit.configuration == 1 and path.startswith("circuit.cbv_"):
                continue
            paths.append(path)
    return paths


def output_names(spec) -> list:
    """The FMU's outputs for the case: :data:`OUTPUTS`, then ``A_<valve>`` for each of its valves.

    Parameters
    ----------
    spec : CaseSpec
        The case.
    """
    return list(OUTPUTS) + [f"A_{valve}" for valve in VALVES[spec.circuit.configuration]]


def interface(spec) -> list:
    """The FMU's variables for the case in value-reference order, one ``"causality type name"``
    line each (``parameter String load.law``): what an exported FMU and the installed hydrosize
    must agree on, since a value reference is a variable's place in this list.

    Parameters
    ----------
    spec : CaseSpec
        The case.
    """
    from hydrosize.specs.params import parts_of, value_at

    lines = [f"input Real {name}" for name in INPUTS]
    for path in parameter_paths(spec):
        *owner, name = parts_of(path)
        if choices(value_at(spec, ".".join(owner)), name):
            kind = "String"
        else:
            kind = "Integer" if type(value_at(spec, path)) is int else "Real"
        lines.append(f"parameter {kind} {path}")
    return lines + [f"output Real {name}" for name in output_names(spec)]


class CoSimulation:
    """One run of a case's circuit, advanced a communication step at a time.

    Parameters
    ----------
    spec : CaseSpec
        The case; its solver section sets the method, step and tolerance.
    values : dict, optional
        Path -> value: the case's values the master set (:func:`parameter_paths`), validated
        (``load.law: none`` leaves the rod to ``F_ext`` alone, where the master's model carries the load).

    Raises
    ------
    pydantic.ValidationError
        A value its field refuses.
    hydrosize.specs.params.PathError
        A path the case does not have.

    Attributes
    ----------
    spec : CaseSpec
        The case with ``values`` set.
    time_s : float
        The time the run has reached, s.
    """

    def __init__(self, spec, values=None):
        self.spec = with_values(spec, values, whole=True) if values else spec
        spec = self.spec
        self.params = parameter_vector(spec.circuit, spec.load)
        self.step_s = float(spec.step_s)
        self.method = METHODS[spec.method]
        self.rtol = float(spec.rtol or 0.0)
        self.y0 = initial_state(spec.circuit, spec.load, spec.initial)
        self.time_s = 0.0
        self._run = None
        self._aux = np.zeros(L.N_AUX)
        self._u_v = 0.0
        self._diverged = None

    def start(self, u_v: float, time_s: float = 0.0, force_n: float = 0.0):
        """Start the run at ``time_s`` from the case's initial state, the command at ``u_v``.

        Parameters
        ----------
        u_v : float
            The command at the start, V.
        time_s : float
            The start time, s.
        force_n : float
            ``F_ext`` at the start, N.
        """
        self.params[L.EXTERNAL_FORCE] = force_n
        u_grid = np.array([u_v, u_v])
        self._run = list(start_run(self.y0, self.params, u_grid, 1, 1, self.method, self.rtol))
        self.time_s = float(time_s)
        self._u_v = float(u_v)
        circuit_rhs(self._run[0], u_v, self.params, np.empty(self.y0.shape[0]), self._aux)

    def steps_in(self, h_s: float) -> int:
        """The case's steps in a communication step ``h_s``; ValueError where it is not a whole number of them.

        Parameters
        ----------
        h_s : float
            The communication step, s.
        """
        if not math.isfinite(h_s):
            raise ValueError(f"communication step {h_s} s: give a finite multiple of the case's {self.step_s:g} s steps")
        m = int(round(h_s / self.step_s))
        if m < 1 or abs(m * self.step_s - h_s) > 1e-9 * max(h_s, self.step_s):
            raise ValueError(f"communication step {h_s:g} s is not a whole number of the case's {self.step_s:g} s "
                             "steps (solver.step_s): give a multiple of it")
        return m

    def advance(self, t_s: float, h_s: float, u_v: float, u_rate_v_s: float = 0.0, force_n: float = 0.0):
        """Carry the run on from ``t_s`` over the communication step ``h_s``.

        Parameters
        ----------
        t_s : float
            The communication point the step starts at, s: where the run is.
        h_s : float
            The communication step, s: a whole number of the case's steps.
        u_v : float
            The command at ``t_s``, V.
        u_rate_v_s : float
            Its rate over the step, V/s (0: held).
        force_n : float
            ``F_ext`` over the step, N.

        Raises
        ------
        ValueError
            ``t_s`` is not where the run is, ``h_s`` no whole number of steps, or the run
            diverged before (restore a state saved before that).
        hydrosize.errors.SimulationDiverged
            The run left the physical domain; the message names when and which state.
        """
        if self._run is None:
            self.start(u_v, t_s, force_n)
        if self._diverged is not None:
            raise ValueError(f"the run diverged ({self._diverged}); restore a state saved before it")
        if abs(t_s - self.time_s) > 1e-9 * max(1.0, abs(t_s)):
            raise ValueError(f"a step from {t_s:g} s, but the run is at {self.time_s:g} s (restore a saved state "
                             "to go back)")
        m = self.steps_in(h_s)
        u_grid = u_v + u_rate_v_s * (np.arange(m + 1) * self.step_s)
        y, last, work, states, aux_out, u_out, position = self._run
        if force_n != self.params[L.EXTERNAL_FORCE]:
            self.params[L.EXTERNAL_FORCE] = force_n
            # RKC and TR-BDF2 carry the derivative from the last step's end, taken again only
            # where the command jumped: a new force is a jump too.
            work[8][C_U_K0] = math.nan
        position[POS_ROW], position[POS_UNTIL_RECORD], position[POS_STEP] = 1, m, 0
        status, bad, t_fail = advance_run(y, last, self.params, u_grid, self.step_s, m, m, self.method, work,
                                          states, aux_out, u_out, position, m)
        if status != STATUS_OK:
            error = divergence(self.params, status, bad, t_s + t_fail, y, last)
            self._diverged = str(error)
            raise error
        self._aux[:] = aux_out[1]
        self._u_v = float(u_grid[m])
        self.time_s = t_s + h_s

    def outputs(self) -> dict:
        """The outputs (:func:`output_names`: :data:`OUTPUTS` and each valve's opening area ``A_<valve>``,
        m^2) where the run is."""
        y = self._run[0] if self._run is not None else self.y0
        out = {name: float(self._aux[aux] if aux is not None else y[state])
               for name, (_, _, aux, state) in OUTPUTS.items()}
        for valve, index in VALVES[self.spec.circuit.configuration].items():
            out[f"A_{valve}"] = float(self._aux[index])
        return out

    def snapshot(self):
        """Everything the run carries, copied: :meth:`restore` goes back to it."""
        return copy.deepcopy((self._run, self._aux, self._u_v, self.time_s, self.params, self._diverged))

    def restore(self, snapshot):
        """Go back to a :meth:`snapshot` (a copy of it: the snapshot can be restored again).

        Parameters
        ----------
        snapshot : object
            What :meth:`snapshot` returned.
        """
        self._run, self._aux, self._u_v, self.time_s, self.params, self._diverged = copy.deepcopy(snapshot)

