"""Named parameter sets: the values the thesis never prints, with the evidence for each.

Every parameter the thesis prints is a spec default (``hydrosize/specs/circuit.py``).
The ones it leaves open decide the behaviour, so they come as a set named
after its source, as PyBaMM names its parameter sets. A case picks one with
``parameter_set:`` (default :data:`DEFAULT_PARAMETER_SET`); a value the spec
gives itself wins over the set's.

- ``thesis_rig_2026``: calibrated against the thesis's own evidence (its
  identified families, Tables 6.1/6.2, and its chapter 5 findings) by the
  stated searches of ``configs/thesis_rig/`` (rerun: ``make thesis-rig``).
- ``first_guess_2025``: hydrosize's first guesses, before any calibration
  (no displacement limit, no arm weight): earlier results rerun with it.

>>> from hydrosize.specs.parameter_sets import PARAMETER_SETS
>>> PARAMETER_SETS["thesis_rig_2026"].values["circuit.pump.time_constant_s"].value
0.3
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Optional

from hydrosize.specs.params import PathError, parts_of, section_of, set_value

__all__ = ["DEFAULT_PARAMETER_SET", "PARAMETER_SETS", "apply_parameter_set", "default_value", "ParameterSet",
           "SetValue"]

DEFAULT_PARAMETER_SET = "thesis_rig_2026"


@dataclass(frozen=True)
class SetValue:
    """One value of a set (SI, the spec field's unit; None where the field allows it) and why.

    Attributes
    ----------
    value : float or None
        The value, in the spec field's unit (None: the field's "no limit").
    evidence : str
        Why this value: the thesis's evidence or the guess it is.
    """

    value: Optional[float]
    evidence: str


@dataclass(frozen=True)
class ParameterSet:
    """A named set of values for dotted spec paths (``circuit.pump.time_constant_s``).

    Attributes
    ----------
    name : str
        The set's name, as a case's ``parameter_set`` gives it.
    source : str
        Where the values come from.
    values : dict of str to SetValue
        The values by dotted spec path.
    """

    name: str
    source: str
    values: dict


_TABLES_6 = ("Tables 6.1/6.2: the shortest lag at which the 1/2 fits of the 12-point chirp grid "
             "(4 loads x 3 amplitudes) have b1 within 2x of the tables' ranges and every pole slower "
             "than 15 rad/s, in both configurations (b1 0.135-0.148 and 0.101-0.148 against "
             "0.117-0.411 and 0.011-0.138); at 0.03 s the plant is first order in the band "
             "(a pole at 33 rad/s): every one of the 24 fits has a pole faster than 15 rad/s and b1 "
             "beyond 2x the range")
_CONFIG2_NEAR_OPTIMAL = ("section 5.4.2: configuration 2's baseline (2/1.5 turns, pilot ratios 1) is near "
                         "optimal; the smallest hose volume of 1, 2, 4, 8 m of 1/2 in hose at which its "
                         "retraction limit cycle at 245 kg is gone (8 oscillations); a 400-evaluation 4-parameter "
                         "MNM then finds nothing better; at 1.3e-4 m^3 the cycle runs through every retraction "
                         "lobe (RMS jerk 807 at 245 kg)")

PARAMETER_SETS = {
    "thesis_rig_2026": ParameterSet(
        "thesis_rig_2026",
        "calibrated against the thesis's evidence by configs/thesis_rig/ (docs/model.md, 'Calibration')",
        {
            "circuit.pump.time_constant_s": SetValue(0.3, _TABLES_6),
            "circuit.pump.leakage_m3_s_per_pa": SetValue(
                1e-12, "the first guess kept: section 5.4.2 is met by the line volumes at it (0.6 L/min at "
                       "100 bar, 99 % volumetric efficiency at full flow; 5e-12 also passes with 5e-4 m^3 "
                       "hoses, but the search walks the less-known volumes first)"),
            "circuit.pump.displacement_m3_per_rev": SetValue(28e-6, "Table 4.1: 28 cm^3/rev at 1775 rpm"),
            "circuit.lines.volume_a_m3": SetValue(1e-3, _CONFIG2_NEAR_OPTIMAL),
            "circuit.lines.volume_b_m3": SetValue(1e-3, _CONFIG2_NEAR_OPTIMAL),
            "load.arm_mass_kg": SetValue(
                80.0, "sections 5.5/6.4: configuration 1 vibrates retracting at low load; with the arm's own "
                      "80 kg (M_eq, piston, rod and arm) in the position load, 0 kg retraction runs through "
                      "the POCVs' critical-load band and vibrates; without it 0 kg is smooth"),
        }),
    "first_guess_2025": ParameterSet(
        "first_guess_2025",
        "hydrosize's first guesses, before calibration (docs/model.md of 2025)",
        {
            "circuit.pump.time_constant_s": SetValue(0.03, "guess: tens of ms for a swash-plate pump"),
            "circuit.pump.leakage_m3_s_per_pa": SetValue(1e-12, "guess"),
            "circuit.pump.displacement_m3_per_rev": SetValue(None, "no limit"),
            "circuit.lines.volume_a_m3": SetValue(1.3e-4, "guess: 1 m of 1/2 in hose"),
            "circuit.lines.volume_b_m3": SetValue(1.3e-4, "guess: 1 m of 1/2 in hose"),
            "load.arm_mass_kg": SetValue(0.0, "Table 4.2 read literally: the attached mass only"),
        }),
}


def default_value(path: str):
    """The default set's value at ``path`` (the spec field's default).

    Parameters
    ----------
    path : str
        A dotted spec path the default set gives (``circuit.pump.time_constant_s``);
        another is a KeyError.
    """
    return PARAMETER_SETS[DEFAULT_PARAMETER_SET].values[path].value


def apply_parameter_set(data: dict, circuit_fields=None) -> dict:
    """``data`` (a raw case spec) with its parameter set's values filled in where it gives none.

    ``circuit_fields`` maps a configuration to the fields of its circuit: a set's value for a
    section that configuration does not have (a counterbalance valve's, in configuration 1)
    is left out. Without it every value is filled.

    A section given as a validated object counts by the fields that were set on it
    (``model_dump(exclude_unset=True)``; its defaults are the default set's, not the
    chosen one's) and comes back as an object of its own type, so a spec being
    validated on assignment keeps objects where it had them. An unknown set name
    is left for the field to report.

    Parameters
    ----------
    data : dict
        The raw case spec; it is not changed (a shallow copy comes back).
    circuit_fields : dict of int to set of str, optional
        Configuration -> the field names of its circuit spec.
    """
    name = data.get("parameter_set", DEFAULT_PARAMETER_SET)
    chosen = PARAMETER_SETS.get(name) if isinstance(name, str) else None  # a list, a mapping: the field's to name
    if chosen is None:
        return data
    data = dict(data)
    by_section = {}
    for path, item in chosen.values.items():
        section, rest = section_of(path)
        by_section.setdefault(section, []).append((rest, item.value))
    for section, values in by_section.items():
        given = data.get(section)
        if given is None and section != "load":  # no circuit: nothing to fill
            continue
        if given is not None and not isinstance(given, dict) and not hasattr(given, "model_dump"):
            continue  # neither a mapping nor a section: validation names it
        model_type = None if given is None or isinstance(given, dict) else type(given)
        mapping = {} if given is None else (given if model_type is None else given.model_dump(exclude_unset=True))
        if section == "circuit" and circuit_fields is not None:
            configuration = mapping.get("configuration")
            fields = circuit_fields.get(configuration) if isinstance(configuration, int) else None
            if fields is not None:
                values = [(rest, value) for rest, value in values if parts_of(rest)[0] in fields]
        filled = _filled(mapping, values)
        data[section] = filled if model_type is None else model_type.model_validate(filled)
    return data


def _filled(mapping: dict, values) -> dict:
    """A copy of ``mapping`` with ``values`` [(path in the section, value)] set where absent."""
    out = copy.deepcopy(mapping)
    for path, value in values:
        try:
            set_value(out, path, value, if_absent=True)
        except PathError:
            pass  # a section given as something else: validation names it
    return out
