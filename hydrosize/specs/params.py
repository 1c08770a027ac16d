"""The parameter space: every spec value named by one dotted path, read by one
getter, set by one setter, and described by one :class:`Parameter` record.

A path runs from the spec's root: ``circuit.cbv_a.screw_turns``,
``load.arm_mass_kg``, ``circuit.pump.time_constant_s``. In ``optimize.parameters``
and ``calibrate.parameters`` a circuit field may also be written from the
circuit (``cbv_a.screw_turns``, Table 5.1's names): :func:`full_path` says how a
name is read.

One policy for a name that is not there: the getter (:func:`value_at`) and
:func:`with_values` raise :class:`PathError`, naming the path and the fields
that are there. The setter (:func:`set_value`) writes into a raw spec (what
YAML gives, or a ``model_dump``): a section the raw spec leaves out is made
(the schema's defaults fill the rest), and a name the schema does not have is
refused when the spec is validated.

>>> set_value(data := {}, "load.arm_mass_kg", 40.0)
>>> data
{'load': {'arm_mass_kg': 40.0}}
>>> value_at(data, "load.arm_mass_kg")
40.0
"""
from __future__ import annotations

import copy
import math
from collections.abc import Mapping, MutableMapping
from dataclasses import dataclass
from typing import Optional

from pydantic import BaseModel

__all__ = ["FITTED_SECTIONS", "Parameter", "PathError", "REFUSED", "checked_bounds", "full_path", "number_field",
           "parameter", "parts_of", "section_of", "set_value", "unit_of", "value_at", "with_values"]

#: The sections whose numeric fields a search (optimize, calibrate) may move: the physics of the rig.
#: The others are the experiment (signal, initial), the numerics (solver, metrics) or a stage's settings;
#: ``hydrosize sweep --over`` takes any of them.
FITTED_SECTIONS = ("circuit", "load")

#: Fields of the fitted sections a search refuses, and why.
REFUSED = {
    "circuit.configuration": "it chooses the circuit, it is no value of one: make a case per configuration",
    "load.attached_mass_kg": "the loads are the experiment's: optimize.loads and each record's load_kg give them",
    "load.centre_position_m": "it is where the arm hangs, a geometric datum of the load law, not an unknown",
}


class PathError(ValueError):
    """A dotted path that names no field of the spec; the message says which and what is there."""


def parts_of(path: str) -> list:
    """The names along ``path``.

    Parameters
    ----------
    path : str
        A dotted path (``load.arm_mass_kg``); anything not a str is refused like an empty one.

    Raises
    ------
    PathError
        An empty path or an empty name in it (``load..arm_mass_kg``).
    """
    parts = path.split(".") if isinstance(path, str) else [""]
    if not all(part.strip() for part in parts):
        raise PathError(f"{path!r}: not a dotted path (write section.field, e.g. load.arm_mass_kg)")
    return parts


def section_of(path: str) -> tuple:
    """``(section, rest)`` of a path from the spec's root (``('load', 'arm_mass_kg')``); rest is
    ``''`` for a section alone.

    Parameters
    ----------
    path : str
        A dotted path from the spec's root.

    Raises
    ------
    PathError
        As :func:`parts_of`.
    """
    parts = parts_of(path)
    return parts[0], ".".join(parts[1:])


def full_path(name: str, spec) -> str:
    """The path from the spec's root of a search parameter's ``name``: itself where it starts with
    a section of ``spec`` (``load.arm_mass_kg``), else the circuit's field (``cbv_a.screw_turns``
    is ``circuit.cbv_a.screw_turns``).

    Parameters
    ----------
    name : str
        As a search section writes it (``load.arm_mass_kg``, ``cbv_a.screw_turns``).
    spec : CaseSpec
        The spec whose type's fields are its sections.
    """
    head = parts_of(name)[0]
    return name if head in type(spec).model_fields else f"circuit.{name}"


def _fields(node) -> list:
    if isinstance(node, BaseModel):
        return list(type(node).model_fields)
    if isinstance(node, Mapping):
        return list(node)
    return []


def value_at(node, path: str):
    """The value at ``path`` in a spec (or a section of one) or in a raw spec mapping: the one getter.

    Parameters
    ----------
    node : pydantic.BaseModel or mapping
        A validated spec or section, or a raw spec (or section) mapping.
    path : str
        Dotted path from ``node``'s root.

    Raises
    ------
    PathError
        A name along the path that is not there; the message names the fields that are.
    """
    parts = parts_of(path)
    current = node
    for depth, part in enumerate(parts):
        fields = _fields(current)
        if part not in fields:
            where = ".".join(parts[:depth]) or "the spec's top level"
            if current is None:
                raise PathError(f"{path}: the spec gives no {where} section")
            there = ", ".join(fields) if fields else "none (not a section)"
            raise PathError(f"{path}: no field {part!r} in {where}; fields there: {there}")
        current = current[part] if isinstance(current, Mapping) else getattr(current, part)
    return current


def set_value(data: MutableMapping, path: str, value, *, if_absent: bool = False) -> None:
    """Set ``path`` to ``value`` in the raw spec mapping ``data``: the one setter.

    Sections along the path that ``data`` leaves out are made as mappings; a name the schema
    does not have is the validation's to refuse.

    Parameters
    ----------
    data : mutable mapping
        A raw spec (or section), changed in place.
    path : str
        Dotted path from ``data``'s root.
    value
        The value, in the field's unit.
    if_absent : bool
        Leave a value ``data`` already gives (a parameter set's fill).

    Raises
    ------
    PathError
        A section along the path that ``data`` gives as something other than a mapping.
    """
    parts = parts_of(path)
    node = data
    for depth, part in enumerate(parts[:-1]):
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        elif not isinstance(child, MutableMapping):
            raise PathError(f"{path}: {'.'.join(parts[:depth + 1])} is {child!r}, not a section")
        node = child
    if not (if_absent and parts[-1] in node):
        node[parts[-1]] = value


def with_values(spec, values: Mapping, *, whole: bool = False, dumped: Optional[dict] = None):
    """``spec`` (a validated spec) with the values at the dotted paths of ``values`` set, validated.

    Parameters
    ----------
    spec : CaseSpec
        The spec; it is not changed.
    values : mapping
        Path from the spec's root -> value, in the field's unit.
    whole : bool
        Validate the whole spec again (its cross-checks too); default only the
        sections set, which is what a search needs thousands of times.
    dumped : dict, optional
        ``spec.model_dump()`` (or, without ``whole``, the dumps of the sections set, by
        section), when the caller keeps one; it is not changed.

    Raises
    ------
    PathError
        A path that names no field of ``spec``.
    pydantic.ValidationError
        A value the field refuses.
    """
    for path in values:
        value_at(spec, path)
    data = spec.model_dump() if dumped is None else dumped
    if whole:
        data = copy.deepcopy(data)
        for path, value in values.items():
            set_value(data, path, value)
        return type(spec).model_validate(data)
    by_section = {}
    for path, value in values.items():
        section, rest = section_of(path)
        by_section.setdefault(section, {})[rest] = value
    update = {}
    for section, items in by_section.items():
        section_data = copy.deepcopy(data[section])
        for rest, value in items.items():
            set_value(section_data, rest, value)
        update[section] = type(getattr(spec, section)).model_validate(section_data)
    return spec.model_copy(update=update)


@dataclass(frozen=True)
class Parameter:
    """A spec value a search moves: where it is, its box, its scale and its unit.

    Attributes
    ----------
    name : str
        As the spec writes it (``cbv_a.screw_turns``, ``load.arm_mass_kg``).
    path : str
        From the spec's root (``circuit.cbv_a.screw_turns``).
    lower, upper : float
        The search box, in the field's unit, inside its physical range.
    scale : str
        ``log`` or ``linear``: the space the search walks.
    unit : str
        The field's unit, from its name (``_pa`` Pa, ``_m3`` m^3, ...; ``-`` for a ratio or a count).
    tie : str or None
        The path of the parameter whose value it takes (calibrate's ``same_as``); None: it is free.
    """

    name: str
    path: str
    lower: float = -math.inf
    upper: float = math.inf
    scale: str = "linear"
    unit: str = "-"
    tie: Optional[str] = None

    @property
    def log(self) -> bool:
        """True if the search walks the logarithm of the value."""
        return self.scale == "log"


# Unit of a field by the end of its name, longest first.
_UNITS = (("_m3_s_per_pa", "m^3/(s Pa)"), ("_m2_per_pa", "m^2/Pa"), ("_m3_per_rev", "m^3/rev"),
          ("_n_s_per_m", "N s/m"), ("_n_per_kg_m", "N/(kg m)"), ("_n_per_m", "N/m"), ("_kg_m3", "kg/m^3"),
          ("_m_s", "m/s"), ("_rad_s", "rad/s"), ("_pa_s", "Pa s"), ("_pa", "Pa"), ("_m3", "m^3"),
          ("_m2", "m^2"), ("_kg", "kg"), ("_hz", "Hz"), ("_s", "s"), ("_m", "m"), ("_n", "N"), ("_v", "V"),
          ("_rpm", "rpm"), ("_turns", "turns"))


def unit_of(path: str) -> str:
    """The unit a field's name carries (``volume_a_m3``: ``m^3``); ``-`` where it names none.

    Parameters
    ----------
    path : str
        A dotted path (or a field name alone); its last name is read.
    """
    leaf = parts_of(path)[-1]
    return next((unit for suffix, unit in _UNITS if leaf.endswith(suffix)), "-")


def parameter(spec, name: str, bounds, *, where: str, scale: Optional[str] = None, tie: Optional[str] = None,
              check_start: bool = False) -> Parameter:
    """The :class:`Parameter` a search section names, checked against ``spec``.

    Parameters
    ----------
    spec : CaseSpec
        The spec the search runs on (its circuit decides which valve fields exist).
    name : str
        As written in the section (see :func:`full_path`).
    bounds : (float, float) or None
        The search box; None for a tied parameter (it takes its target's box).
    where : str
        The spec field the name came from, for messages (``optimize.parameters.cbv_a.screw_turns``).
    scale : {'log', 'linear'}, optional
        Default: log where the box is strictly positive (calibrate's rule), else linear.
    tie : str, optional
        The path of the parameter it takes its value from.
    check_start : bool
        Require the spec's own value inside the box (it is the search's start).

    Raises
    ------
    ValueError
        A path outside :data:`FITTED_SECTIONS`, a refused field (:data:`REFUSED`), a name that is not a
        number field, reversed bounds, bounds outside the field's physical range, a log scale on a box
        that is not positive, or (``check_start``) a start outside the box; the message names ``where``.
    """
    path = full_path(name, spec)
    section = section_of(path)[0]
    if section not in FITTED_SECTIONS:
        raise ValueError(f"{where}: {section} is not the rig's physics (a search moves {' and '.join(FITTED_SECTIONS)} "
                         f"fields); to vary it, sweep it (hydrosize sweep --over {path}=...)")
    if path in REFUSED:
        raise ValueError(f"{where}: cannot be searched: {REFUSED[path]}")
    info = number_field(spec, path)
    if info is None:
        known = _number_fields_near(spec, path)
        raise ValueError(f"{where}: not a number field of this case's {section}"
                         f"{' (configuration ' + str(spec.circuit.configuration) + ')' if section == 'circuit' else ''}"
                         f"; number fields there: {known}")
    unit = unit_of(path)
    if bounds is None:
        return Parameter(name, path, scale=scale or "linear", unit=unit, tie=tie)
    lower, upper = checked_bounds(where, bounds, info)
    if scale is None:
        scale = "log" if lower > 0 else "linear"
    elif scale == "log" and lower <= 0:
        raise ValueError(f"{where}: a log scale needs a positive lower bound (got {lower:g})")
    if check_start:
        start = float(value_at(spec, path))
        if not lower <= start <= upper:
            raise ValueError(f"{where}: the case's value {start:g} (the search's start) lies outside the bounds "
                             f"[{lower:g}, {upper:g}]")
    return Parameter(name, path, lower, upper, scale, unit, tie)


def number_field(spec, path: str):
    """The pydantic field at ``path`` if it holds a number (float or int), else None.

    Parameters
    ----------
    spec : CaseSpec
        The validated spec.
    path : str
        Dotted path from the spec's root.

    Returns
    -------
    pydantic.fields.FieldInfo or None
        None also where the path leads nowhere, or the field is no plain float or int
        (an optional one, a list, a choice such as ``configuration``).
    """
    parts = parts_of(path)
    try:
        model = value_at(spec, ".".join(parts[:-1]))
    except PathError:
        return None
    if not isinstance(model, BaseModel):
        return None
    info = type(model).model_fields.get(parts[-1])
    if info is None or info.annotation not in (float, int):
        return None
    return info


def _number_fields_near(spec, path: str) -> str:
    """The number fields of the deepest section along ``path`` that exists, as paths."""
    parts = parts_of(path)
    for depth in range(len(parts) - 1, 0, -1):
        try:
            model = value_at(spec, ".".join(parts[:depth]))
        except PathError:
            continue
        if isinstance(model, BaseModel):
            prefix = ".".join(parts[:depth])
            names = [f"{prefix}.{n}" for n, f in type(model).model_fields.items() if f.annotation in (float, int)]
            sections = [f"{prefix}.{n}" for n, f in type(model).model_fields.items()
                        if isinstance(getattr(model, n), BaseModel)]
            return ", ".join(names + [f"{s}.*" for s in sections]) or "none"
    return "none"


def checked_bounds(where: str, bounds, info) -> tuple:
    """``(lower, upper)`` of a search box, checked: ordered, and inside the physical range of the
    field ``info``; ValueError naming ``where`` otherwise.

    Parameters
    ----------
    where : str
        The spec field the bounds came from, for messages.
    bounds : (float, float)
        The search box, in the field's unit.
    info : pydantic.fields.FieldInfo
        The field (:func:`number_field`); its ``gt``/``ge``/``lt``/``le`` limits are the
        physical range.
    """
    lower, upper = float(bounds[0]), float(bounds[1])
    if not lower < upper:
        raise ValueError(f"{where}: lower bound {lower:g} must be below upper bound {upper:g}")
    low_ok, high_ok, allowed = _physical_range(info)
    if not (low_ok(lower) and high_ok(upper)):
        raise ValueError(f"{where}: bounds [{lower:g}, {upper:g}] leave the physical range {allowed}")
    return lower, upper


def _physical_range(info):
    import annotated_types as at

    low, high, text_low, text_high = (lambda v: True), (lambda v: True), "(-inf", "inf)"
    for item in info.metadata:
        if isinstance(item, at.Gt):
            low, text_low = (lambda v, b=item.gt: v > b), f"({item.gt:g}"
        elif isinstance(item, at.Ge):
            low, text_low = (lambda v, b=item.ge: v >= b), f"[{item.ge:g}"
        elif isinstance(item, at.Lt):
            high, text_high = (lambda v, b=item.lt: v < b), f"{item.lt:g})"
        elif isinstance(item, at.Le):
            high, text_high = (lambda v, b=item.le: v <= b), f"{item.le:g}]"
    return low, high, f"{text_low}, {text_high}"

