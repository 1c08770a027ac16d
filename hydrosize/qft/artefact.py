"""The ``qft.h5`` artefact (``kind="qft_design"``), and reading the plant
family of an ``identify.h5`` (``kind="identification"``).

An identification artefact's ``family/`` group holds one subgroup per case
with datasets ``num`` and ``den`` (coefficients, highest power first); a case
whose group has a true ``flagged`` attribute is skipped; the group attribute
``nominal`` (a case name) picks the nominal plant, else the first case.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from hydrosize.artefacts import atomic_path, open_artefact, provenance
from hydrosize.errors import UserError
from hydrosize.lti import PlantFamily
from hydrosize.qft.family import family_from_list
from hydrosize.lti import DiscreteFilter, Zpk

KIND = "qft_design"


def read_identified_family(path) -> PlantFamily:
    """The discrete plant set of an identification artefact.

    Parameters
    ----------
    path : path-like
        ``identify.h5``.

    Returns
    -------
    PlantFamily

    Raises
    ------
    UserError
        Missing file, wrong kind, no ``family/`` group or no usable case.
    """
    with open_artefact(path, "identification") as f:
        if "family" not in f:
            raise UserError(f"{path}: no family/ group")
        group = f["family"]
        names, num, den = [], [], []
        for name in sorted(group):
            case = group[name]
            if not isinstance(case, h5py.Group) or "num" not in case or "den" not in case:
                continue
            if bool(case.attrs.get("flagged", False)):
                continue
            names.append(name)
            num.append(np.asarray(case["num"], dtype=float))
            den.append(np.asarray(case["den"], dtype=float))
        if not names:
            raise UserError(f"{path}: family/ holds no unflagged case with num and den")
        nominal = group.attrs.get("nominal")
        if isinstance(nominal, bytes):
            nominal = nominal.decode()
        if nominal is not None and nominal not in names:
            raise UserError(f"{path}: family/ nominal {nominal!r} is not one of its cases")
        return family_from_list(num, den, names.index(nominal) if nominal is not None else 0)


def _put(group, name, data, units, **attrs):
    data = np.asarray(data)
    if data.dtype.kind == "U":
        data = data.astype(h5py.string_dtype())
    ds = group.create_dataset(name, data=data, compression="gzip" if data.size > 1000 else None)
    ds.attrs["units"] = units
    ds.attrs.update(attrs)
    return ds


def _write_zpk(group, zpk: Zpk, discrete=None):
    num, den = zpk.num_den()
    _put(group, "gain", zpk.gain, "-", description="gain of s^integrators G(s) at s -> 0 (normalised form)")
    _put(group, "zeros_rad_s", np.asarray(zpk.zeros_rad_s, dtype=float), "rad/s", description="real zeros of (s/z+1)")
    _put(group, "poles_rad_s", np.asarray(zpk.poles_rad_s, dtype=float), "rad/s", description="real poles of (s/p+1)")
    _put(group, "complex_zeros", np.asarray(zpk.complex_zeros, dtype=float).reshape(-1, 2), "rad/s, -", description="rows wn, zeta")
    _put(group, "complex_poles", np.asarray(zpk.complex_poles, dtype=float).reshape(-1, 2), "rad/s, -", description="rows wn, zeta")
    _put(group, "num", num, "-", description="numerator in s, highest power first")
    _put(group, "den", den, "-", description="denominator in s, highest power first")
    group.attrs["integrators"] = zpk.integrators
    group.attrs["hf_gain_db"] = zpk.hf_gain_db
    group.attrs["relative_degree"] = zpk.relative_degree
    group.attrs["formula"] = zpk.describe()
    if discrete is not None:
        d = group.create_group("discrete")
        _put(d, "num", discrete.num, "-", description="numerator in z, highest power first")
        _put(d, "den", discrete.den, "-", description="denominator in z, highest power first")
        _put(d, "sos", discrete.sos, "-", description="second-order sections b0 b1 b2 a0 a1 a2")
        d.attrs["sample_time_s"] = discrete.sample_time_s
        d.attrs["method"] = discrete.method
        d.attrs["prewarp_frequency_rad_s"] = np.nan if discrete.prewarp_frequency_rad_s is None else discrete.prewarp_frequency_rad_s
        d.attrs["nyquist_gain_db"] = discrete.nyquist_gain_db


def _write_table(group, rows):
    t = group.create_group("table")
    _put(t, "spec", np.array([r.spec for r in rows]), "-")
    _put(t, "required", np.array([r.required for r in rows]), "-")
    _put(t, "met", np.array([r.met for r in rows]), "-")
    _put(t, "worst_margin", np.array([r.worst_margin for r in rows], dtype=float), "see margin_units")
    _put(t, "margin_units", np.array([r.margin_units for r in rows]), "-")
    _put(t, "worst_frequency_rad_s", np.array([r.worst_frequency_rad_s for r in rows], dtype=float), "rad/s")
    _put(t, "worst_time_s", np.array([r.worst_time_s for r in rows], dtype=float), "s")
    _put(t, "worst_plant", np.array([r.worst_plant for r in rows], dtype=int), "-")


def write_qft(path, result, spec_yaml: str, extra_attrs=None) -> Path:
    """Write the ``kind='qft_design'`` artefact atomically.

    Parameters
    ----------
    path : path-like
    result : QftResult
    spec_yaml : str
        The resolved case spec.
    extra_attrs : dict, optional
        More root attributes (the pipeline's hashes).

    Returns
    -------
    Path
    """
    path = Path(path)
    a = result.analysis
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(provenance(KIND, spec_yaml))
            f.attrs.update(extra_attrs or {})
            f.attrs["all_specs_met"] = a.all_specs_met
            f.attrs["wall_time_s"] = result.wall_time_s
            specs = f.create_group("specs")
            w = a.frequency_rad_s
            _put(specs, "frequency_rad_s", w, "rad/s")
            for req in result.requirements:
                mag = np.where(req.applies(w), 20 * np.log10(req.weight.magnitude(w)), np.nan)
                _put(specs, f"{req.name}_db", mag, "dB", description=f"bound of the {req.kind} spec (nan outside its range)")
            if result.tracking is not None:
                on = result.tracking.applies(w)
                _put(specs, "tracking_lower_db", np.where(on, 20 * np.log10(result.tracking.lower(w)), np.nan), "dB")
                _put(specs, "tracking_upper_db", np.where(on, 20 * np.log10(result.tracking.upper(w)), np.nan), "dB")
            _put(f, "design_frequency_rad_s", result.template.frequency_rad_s, "rad/s")
            tg = f.create_group("templates")
            tg.attrs["nominal_index"] = result.template.nominal_index
            _put(tg, "frequency_rad_s", result.template.frequency_rad_s, "rad/s")
            _put(tg, "magnitude_db", result.template.magnitude_db, "dB", description="rows: design frequencies; columns: plants")
            _put(tg, "phase_deg", result.template.phase_deg, "deg")
            _put(tg, "origin", result.design_family.origin, "-")
            bg = f.create_group("bounds")
            bg.attrs["description"] = ("forbidden intervals (low_db, high_db) of |L_0| at each design frequency "
                                       "and nominal-loop phase; nan-padded; -inf/+inf one-sided")
            _put(bg, "frequency_rad_s", result.bounds.composite.frequency_rad_s, "rad/s")
            _put(bg, "phase_deg", result.bounds.composite.phase_deg[0], "deg")
            for name, b in list(result.bounds.per_spec.items()) + [("composite", result.bounds.composite)]:
                g = bg.create_group(name)
                _put(g, "low_db", b.low_db, "dB")
                _put(g, "high_db", b.high_db, "dB")
            mg = bg.create_group("design_margin_db")
            mg.attrs["description"] = "margin of the nominal loop from each bound at the design frequencies"
            for name, m in result.bound_margins_db.items():
                _put(mg, name, m, "dB")
            _write_zpk(f.create_group("controller"), result.controller, result.controller_discrete)
            _write_zpk(f.create_group("prefilter"), result.prefilter, result.prefilter_discrete)
            if result.auto is not None:
                ag = f["controller"]
                ag.attrs["search_rounds"] = result.auto.rounds
                ag.attrs["search_converged"] = result.auto.converged
                ag.attrs["search_wall_time_s"] = result.auto.wall_time_s
                ag.attrs["search_added_plants"] = result.auto.added_plants
            an = f.create_group("analysis")
            an.attrs["all_specs_met"] = a.all_specs_met
            an.attrs["plants"] = a.plants
            for key, value in vars(a.metrics).items():
                an.attrs[key] = np.asarray(value, dtype=float)
            _write_table(an, a.rows)
            _put(an, "frequency_rad_s", w, "rad/s")
            md = an.create_group("margin_db")
            for m in a.margins:
                _put(md, m.name, m.margin_db, "dB")
                _put(md, f"{m.name}_worst_plant", m.worst_plant, "-")
            _put(an, "closed_loop_min_db", a.closed_loop_db.min(axis=0), "dB", description="min over plants of |F T_i|")
            _put(an, "closed_loop_max_db", a.closed_loop_db.max(axis=0), "dB", description="max over plants of |F T_i|")
            _put(an, "time_s", a.time_s, "s")
            _put(an, "step_min", a.step.min(axis=0), "-", description="min over plants of the unit-step response")
            _put(an, "step_max", a.step.max(axis=0), "-")
            _put(an, "step_lower", a.step_lower, "-", description="unit-step response of T_L")
            _put(an, "step_upper", a.step_upper, "-", description="unit-step response of T_U")
            _put(an, "max_real_pole", a.max_real_pole, "1/s", description="largest closed-loop pole real part per plant")
            if result.sampled is not None:
                sg = an.create_group("sampled")
                sg.attrs["all_specs_met"] = result.sampled.all_specs_met
                sg.attrs["broken"] = ", ".join(result.sampled.broken)
                sg.attrs["sample_time_s"] = result.controller_discrete.sample_time_s
                _write_table(sg, result.sampled.rows)
                _put(sg, "max_pole_magnitude", result.sampled.max_pole_magnitude, "-")
    return path


@dataclass
class QftArtefact:
    """What :func:`read_qft` returns.

    Attributes
    ----------
    controller, prefilter : Zpk
    all_specs_met : bool
    table : dict of str -> dict
        Per spec: met, required, worst_margin, worst_frequency_rad_s, worst_plant.
    metrics : dict
    sampled_table : dict or None
    controller_discrete, prefilter_discrete : DiscreteFilter or None
        The sampled pair, where the design has one (``qft.discretise``).
    """

    controller: Zpk
    prefilter: Zpk
    all_specs_met: bool
    table: dict
    metrics: dict
    sampled_table: dict | None
    controller_discrete: DiscreteFilter | None = None
    prefilter_discrete: DiscreteFilter | None = None


def _read_zpk(g) -> Zpk:
    return Zpk(float(g["gain"][()]), tuple(g["zeros_rad_s"][()]), tuple(g["poles_rad_s"][()]),
               tuple(map(tuple, g["complex_zeros"][()])), tuple(map(tuple, g["complex_poles"][()])),
               int(g.attrs["integrators"]))


def _read_discrete(g):
    if "discrete" not in g:
        return None
    d = g["discrete"]
    prewarp = float(d.attrs["prewarp_frequency_rad_s"])
    return DiscreteFilter.from_sos(d["sos"][()], float(d.attrs["sample_time_s"]), str(d.attrs["method"]),
                                   None if np.isnan(prewarp) else prewarp)


def _read_table(g) -> dict:
    t = g["table"]
    specs = [s.decode() if isinstance(s, bytes) else s for s in t["spec"][()]]
    return {s: {"met": bool(t["met"][i]), "required": bool(t["required"][i]),
                "worst_margin": float(t["worst_margin"][i]),
                "worst_frequency_rad_s": float(t["worst_frequency_rad_s"][i]),
                "worst_plant": int(t["worst_plant"][i])} for i, s in enumerate(specs)}


def read_qft(path) -> QftArtefact:
    """Read the controller, prefilter and pass/fail table back from ``qft.h5``."""
    with open_artefact(path, KIND) as f:
        an = f["analysis"]
        return QftArtefact(_read_zpk(f["controller"]), _read_zpk(f["prefilter"]), bool(f.attrs["all_specs_met"]),
                           _read_table(an), {k: an.attrs[k] for k in an.attrs},
                           _read_table(an["sampled"]) if "sampled" in an else None,
                           _read_discrete(f["controller"]), _read_discrete(f["prefilter"]))
