"""The FMU's slave: a pythonfmu ``Fmi2Slave`` around :class:`~hydrosize.fmu.runtime.CoSimulation`.

An exported FMU's script (``resources/hydrosize_actuator.py``) subclasses
:class:`ActuatorSlave`; the FMU's own ``resources/hydrosize_case/export.h5``
(the export's artefact) gives the case. Its variables, value references in
this order:

- inputs ``u`` (V), ``u_rate`` (V/s), ``F_ext`` (N) (:data:`~hydrosize.fmu.runtime.INPUTS`);
- parameters: every number field and choice of the case's circuit, load and initial state by
  its path (``circuit.cbv_a.screw_turns``, ``load.law``), numbers with their unit, bounds and
  description, choices as strings (:func:`~hydrosize.fmu.runtime.parameter_paths`); fixed:
  set before initialisation, checked as the spec checks them when it ends;
- outputs (:data:`~hydrosize.fmu.runtime.OUTPUTS`, and ``A_<valve>``, each valve's opening area).

The model description adds what pythonfmu leaves out: units, bounds, the
outputs as initial unknowns; its GUID is a hash of the export, so one case
exported twice gives one model description.
"""
from __future__ import annotations

import hashlib
import uuid
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

__all__ = ["ActuatorSlave", "BUNDLE", "MODEL_NAME", "case_of_bundle", "hold_namespace"]

#: The FMU's model identifier (its binaries' name) and the class its script defines.
MODEL_NAME = "HydrosizeActuator"
#: The export's artefact inside the FMU's resources.
BUNDLE = Path("hydrosize_case") / "export.h5"


def case_of_bundle(resources) -> tuple:
    """``(spec, guid, interface)`` of the export an FMU's resources hold, its artefact checked on
    reading: the case, the FMU's GUID (a hash of the case, the version and the variables) and
    the variables it was exported with (:func:`~hydrosize.fmu.runtime.interface`).

    Parameters
    ----------
    resources : path-like
        The FMU's resources folder.
    """
    from hydrosize.artefacts.hdf5 import open_artefact, read_spec, texts

    with open_artefact(Path(resources) / BUNDLE, "fmu") as f:
        spec = read_spec(f)
        lines = texts(f["interface"])
        digest = "\n".join([str(f.attrs["spec_sha256"]), str(f.attrs["hydrosize_version"]), *lines])
    return spec, str(uuid.UUID(hashlib.sha256(digest.encode("utf-8")).hexdigest()[:32])), lines


class _Described:
    """Unit, bounds and description on a pythonfmu variable's type element."""

    def __init__(self, name, *, unit=None, minimum=None, maximum=None, **kwargs):
        super().__init__(name, **kwargs)
        self.type_attributes = {key: value for key, value in
                                (("unit", unit), ("min", minimum), ("max", maximum)) if value is not None}

    def to_xml(self) -> Element:
        node = super().to_xml()
        typed = node[0]
        for key, value in self.type_attributes.items():
            typed.set(key, value if isinstance(value, str) else f"{value:.16g}")
        return node


class _Real(_Described, Real):
    pass


class _Integer(_Described, Integer):
    pass


def _bounds(info) -> tuple:
    import annotated_types as at

    low = high = None
    for item in info.metadata:
        if isinstance(item, (at.Gt, at.Ge)):
            low = getattr(item, "gt", getattr(item, "ge", None))
        elif isinstance(item, (at.Lt, at.Le)):
            high = getattr(item, "lt", getattr(item, "le", None))
    return low, high


def hold_namespace(namespace: dict):
    """Take a reference to the FMU script's namespace (its ``globals()``) for pythonfmu's wrapper.

    pythonfmu 0.7's ``findClass`` runs the script in the module's namespace at each
    instantiation, then releases a reference to that namespace that it never took
    (``Py_DECREF`` of ``PyModule_GetDict``'s borrowed one). The script calls this as it runs,
    so each run takes the reference that is released after it. Without it the first instance
    frees the namespace, and the next one in the process (a second FMU, or the same one
    simulated again) finds the module emptied and fails to instantiate. Should the wrapper be
    mended, one reference per instance leaks: harmless.

    Parameters
    ----------
    namespace : dict
        The script's ``globals()``.
    """
    import ctypes

    ctypes.pythonapi.Py_IncRef(ctypes.py_object(namespace))


def _guarded_getter(kind: str, neutral):
    """pythonfmu's ``get_<kind>``, a failure (a wrong value reference or type) said, not raised."""
    def get(self, vrs):
        return self._guarded(lambda: getattr(Fmi2Slave, f"get_{kind}")(self, vrs), vrs, [neutral] * len(vrs))

    get.__name__ = get.__qualname__ = f"get_{kind}"
    get.__doc__ = f"""pythonfmu's ``get_{kind}``, its failure said in the log, not raised.

        Parameters
        ----------
        vrs : list of int
            Value references.
        """
    return get


def _guarded_setter(kind: str):
    """pythonfmu's ``set_<kind>``, a failure (a wrong value reference or type, an output) said, not raised."""
    def set_(self, vrs, values):
        self._guarded(lambda: getattr(Fmi2Slave, f"set_{kind}")(self, vrs, values), vrs, None)

    set_.__name__ = set_.__qualname__ = f"set_{kind}"
    set_.__doc__ = f"""pythonfmu's ``set_{kind}``, its failure said in the log, not raised.

        Parameters
        ----------
        vrs : list of int
            Value references.
        values : list
            Their values.
        """
    return set_


class ActuatorSlave(Fmi2Slave):
    """The case's circuit as an FMI 2.0 co-simulation slave.

    Parameters
    ----------
    **kwargs
        pythonfmu's: ``instance_name``, ``resources`` (the FMU's resources folder, which holds
        the case), ``visible``, ``logger``.
    """

    author = "hydrosize"
    description = "Pump-controlled single-rod hydraulic actuator (hydrosize export-fmu)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from hydrosize import __version__
        from hydrosize.fmu.runtime import INPUTS, OUTPUTS, CoSimulation, choices, interface, number_info
        from hydrosize.specs.params import parts_of, unit_of, value_at

        self.spec, self.guid, lines = case_of_bundle(self.resources)
        spec = self.spec
        if interface(spec) != lines:
            # A value reference is a variable's place in the list: another list would read the wrong ones.
            raise ValueError(f"this FMU's variables are not those the installed hydrosize {__version__} gives its "
                             "case: export it again with the installed hydrosize")
        self.version = __version__
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=None,
                                                    step_size=spec.step_s * spec.record_every)
        self.inputs = {name: 0.0 for name in INPUTS}
        self.values = {}
        self.units = set()
        self.run = None
        self.initialised = False  # exitInitializationMode has been called (parameters are fixed from then)
        self.failed = None        # why the run cannot go on (said at the next step), or None
        self.start_time = 0.0
        at_rest = CoSimulation(spec)  # the outputs before initialisation: the case at rest
        at_rest.start(0.0)
        self.output_values = at_rest.outputs()
        for line in lines:
            causality, kind, name = line.split(" ", 2)
            if causality == "input":
                unit, text = INPUTS[name]
                self._register(_Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                     description=text, unit=unit, getter=lambda n=name: self.inputs[n],
                                     setter=lambda v, n=name: self.inputs.__setitem__(n, float(v))))
            elif causality == "output":
                unit, text = OUTPUTS[name][:2] if name in OUTPUTS else ("m^2", f"opening area of {name[2:]}")
                self._register(_Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                     description=text, unit=unit, getter=lambda n=name: self.output_values[n]))
            else:
                getter = lambda p=name: self.values.get(p, value_at(self.spec, p))   # noqa: E731
                setter = lambda v, p=name: self._set_parameter(p, v)                 # noqa: E731
                *owner, field = parts_of(name)
                model = value_at(spec, ".".join(owner))
                info = type(model).model_fields[field]
                if kind == "String":
                    self._register(String(name, causality=Fmi2Causality.parameter,
                                          variability=Fmi2Variability.fixed,
                                          description=f"{info.description} One of: {', '.join(choices(model, field))}.",
                                          getter=getter, setter=setter))
                    continue
                low, high = _bounds(number_info(model, field))
                unit = unit_of(name)
                variable = _Integer if kind == "Integer" else _Real
                self._register(variable(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                        description=info.description, unit=None if unit == "-" else unit,
                                        minimum=low, maximum=high, getter=getter, setter=setter))

    def _register(self, variable):
        unit = getattr(variable, "type_attributes", {}).get("unit")
        if unit:
            self.units.add(unit)
        self.register_variable(variable, nested=False)

    def _say(self, message: str):
        """Log an error for the importer, one line (pythonfmu passes it on with the importer's logging on)."""
        self.log(f"hydrosize: {message}".replace("\n", "; "), status=Fmi2Status.error)

    def _set_parameter(self, path, value):
        if self.initialised:
            self._say(f"{path} is fixed once initialisation has ended; the value {value!r} is ignored")
            return
        self.values[path] = value

    # -- FMI calls -------------------------------------------------------------------------------
    # pythonfmu 0.7's wrapper releases the slave twice once a call has raised (at the error and
    # again when the instance is freed), so no call raises: each logs what went wrong, and a
    # failed initialisation or step ends the run at the next step (fmi2Discard, terminate).

    def setup_experiment(self, start_time, stop_time, tolerance):
        """Where the run starts (the stop time and tolerance are the case's solver's business).

        Parameters
        ----------
        start_time : float
            The run's start, s.
        stop_time : float or None
            Not used: the run goes on as long as the master steps it.
        tolerance : float or None
            Not used: the case's ``solver.rtol`` is the integrator's.
        """
        self.start_time = float(start_time)

    def exit_initialization_mode(self):
        """Make the run: the case with the parameters the master set, checked as the spec checks
        them (a value its field refuses is logged, and the first step fails with it)."""
        from hydrosize.fmu.runtime import CoSimulation

        self.initialised = True
        try:
            self.run = CoSimulation(self.spec, self.values)
        except Exception as error:
            self.failed = f"the parameters set: {error}"
            self._say(self.failed)
            return
        self.run.start(self.inputs["u"], self.start_time, self.inputs["F_ext"])
        self.output_values = self.run.outputs()

    def do_step(self, current_time, step_size):
        """Advance the run over a communication step with the inputs as set; False (logged) where
        it cannot: parameters refused, a step that is no multiple of the case's, a diverged run.

        Parameters
        ----------
        current_time : float
            The communication point the step starts at, s.
        step_size : float
            The communication step, s: a whole number of the case's steps.
        """
        from hydrosize.errors import SimulationDiverged

        if self.failed is not None:
            self._say(self.failed)
            return False
        if self.run is None:
            self._say("no run to step: initialisation has not ended (or a state saved before it was restored)")
            return False
        try:
            self.run.advance(current_time, step_size, self.inputs["u"], self.inputs["u_rate"], self.inputs["F_ext"])
        except (SimulationDiverged, ValueError, OverflowError) as error:
            self._say(str(error))
            return False
        except Exception as error:    # anything else: said, never raised (see above)
            self._say(f"{type(error).__name__}: {error}")
            return False
        self.output_values = self.run.outputs()
        return True

    # The getters and setters: a wrong value reference or type is the importer's mistake; said,
    # never raised (see above), with a neutral value back.

    def _guarded(self, call, vrs, fallback):
        try:
            return call()
        except Exception as error:
            self._say(f"value references {list(vrs)}: {type(error).__name__}: {error}")
            return fallback

    get_real = _guarded_getter("real", 0.0)
    get_integer = _guarded_getter("integer", 0)
    get_boolean = _guarded_getter("boolean", False)
    get_string = _guarded_getter("string", "")
    set_real = _guarded_setter("real")
    set_integer = _guarded_setter("integer")
    set_boolean = _guarded_setter("boolean")
    set_string = _guarded_setter("string")

    def _get_fmu_state(self):
        return {"run": self.run.snapshot() if self.run is not None else None, "inputs": dict(self.inputs),
                "outputs": dict(self.output_values), "values": dict(self.values), "failed": self.failed,
                "initialised": self.initialised}

    def _set_fmu_state(self, state):
        if state["run"] is None:
            self.run = None
        else:
            if self.run is None:
                from hydrosize.fmu.runtime import CoSimulation

                self.run = CoSimulation(self.spec, state["values"])
            self.run.restore(state["run"])
        self.inputs = dict(state["inputs"])
        self.output_values = dict(state["outputs"])
        self.values = dict(state["values"])
        self.failed = state["failed"]
        self.initialised = state["initialised"]

    # -- the model description -------------------------------------------------------------------

    def to_xml(self, model_options=dict()) -> Element:
        """pythonfmu's model description, with units, the outputs as initial unknowns and no build date.

        Parameters
        ----------
        model_options : dict
            pythonfmu's model options (``canGetAndSetFMUstate``, ...).
        """
        root = super().to_xml(model_options)
        root.attrib.pop("generationDateAndTime", None)   # one case exported twice: one description
        units = Element("UnitDefinitions")
        for unit in sorted(self.units):
            SubElement(units, "Unit", attrib={"name": unit})
        index = list(root).index(root.find("CoSimulation")) + 1
        root.insert(index, units)
        structure = root.find("ModelStructure")
        initial = SubElement(structure, "InitialUnknowns")
        for i, variable in enumerate(self.vars.values()):
            if variable.causality == Fmi2Causality.output:
                SubElement(initial, "Unknown", attrib={"index": str(i + 1)})
        return root
