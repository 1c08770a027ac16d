"""The ``qft.h5`` layout (``kind="qft_design"``), written from a
:class:`~hydrosize.qft.result.QftResult` and read back into one.

Root attributes ``all_specs_met`` (the controller that runs: the sampled one when a
discretisation was asked for), ``continuous_specs_met``, ``wall_time_s``; groups ``specs/`` (each
spec's bound on the analysis grid), ``templates/``, ``bounds/``,
``controller/`` and ``prefilter/`` (each with ``discrete/`` when sampled),
``analysis/`` (the table, margins, envelopes, ``sampled/``, and ``family/``,
the plants it checked); the root dataset ``design_frequency_rad_s``
(docs/qft.md lists every dataset). The requirements and the tracking spec
are rebuilt from the spec on reading; everything else is read as stored.
"""
from __future__ import annotations

from dataclasses import fields

import numpy as np

from hydrosize.artefacts import put_dataset, put_transfer_function, read_transfer_function, text, texts
from hydrosize.lti import PlantFamily
from hydrosize.qft.analysis import Analysis, LoopMetrics, SpecMargin, TableRow
from hydrosize.qft.bounds import Bound, BoundSet
from hydrosize.qft.discretise import SampledAnalysis
from hydrosize.qft.noise import NoiseBandGain
from hydrosize.qft.result import QftResult, SearchSummary
from hydrosize.qft.templates import Template

__all__ = ["fill_qft", "read_qft_group"]

# Root datasets and groups of bounds/ that are not a spec's bound.
_BOUNDS_OTHER = ("frequency_rad_s", "phase_deg", "composite", "design_margin_db")


def _put(group, name, data, units, **attrs):
    # Only long series are worth compressing (the bounds, the analysis grid).
    return put_dataset(group, name, data, units, compress=np.size(data) > 1000, **attrs)


def _floats(dataset) -> np.ndarray:
    return np.asarray(dataset[()])


# --------------------------------------------------------------------------- tables and margins
def _write_table(group, rows):
    t = group.create_group("table")
    _put(t, "spec", np.array([r.spec for r in rows]), "-")
    _put(t, "required", np.array([r.required for r in rows]), "-")
    _put(t, "met", np.array([r.met for r in rows]), "-")
    _put(t, "worst_margin", np.array([r.worst_margin for r in rows], dtype=float), "see margin_units")
    _put(t, "margin_units", np.array([r.margin_units for r in rows]), "-")
    _put(t, "worst_frequency_rad_s", np.array([r.worst_frequency_rad_s for r in rows], dtype=float), "rad/s")
    _put(t, "worst_time_s", np.array([r.worst_time_s for r in rows], dtype=float), "s")
    _put(t, "worst_plant", np.array([r.worst_plant for r in rows], dtype=int), "-",
         description="index in the analysis plant set; -1: the worst plant came from the box (worst_parameters)")
    _put(t, "method", np.array([r.method for r in rows]), "-", description="how the worst case was found")
    width = max((len(r.worst_parameters) for r in rows), default=0)
    _put(t, "worst_parameters", np.array([list(r.worst_parameters) + [np.nan] * (width - len(r.worst_parameters))
                                          for r in rows], dtype=float).reshape(len(rows), width),
         "parameter units", description="the worst plant's parameters (the analysis's parameter_names)")


def _read_table(group) -> list:
    t = group["table"]
    columns = {name: t[name][()] for name in ("required", "met", "worst_margin", "worst_frequency_rad_s",
                                              "worst_time_s", "worst_plant")}
    units = texts(t["margin_units"])
    methods = texts(t["method"])
    parameters = _floats(t["worst_parameters"])
    return [TableRow(spec, bool(columns["required"][i]), bool(columns["met"][i]), float(columns["worst_margin"][i]),
                     units[i], float(columns["worst_frequency_rad_s"][i]), float(columns["worst_time_s"][i]),
                     int(columns["worst_plant"][i]), tuple(float(v) for v in parameters[i] if np.isfinite(v)),
                     methods[i])
            for i, spec in enumerate(texts(t["spec"]))]


def _write_margins(group, margins):
    md = group.create_group("margin_db")
    for m in margins:
        _put(md, m.name, m.margin_db, "dB")
        _put(md, f"{m.name}_worst_plant", m.worst_plant, "-")
        if m.worst_parameters is not None:
            _put(md, f"{m.name}_worst_parameters", m.worst_parameters, "parameter units",
                 description="rows: frequencies; columns: the analysis's parameter_names")


def _read_margins(group, frequency_rad_s, rows) -> list:
    # In the table's order (the order the specs were checked in).
    md = group["margin_db"]
    return [SpecMargin(r.spec, frequency_rad_s, _floats(md[r.spec]), _floats(md[f"{r.spec}_worst_plant"]),
                       _floats(md[f"{r.spec}_worst_parameters"]) if f"{r.spec}_worst_parameters" in md else None)
            for r in rows if r.spec in md]


# --------------------------------------------------------------------------- families
def _write_family(group, family: PlantFamily):
    g = group.create_group("family")
    g.attrs["description"] = "the plants the analysis checked; coefficients highest power first"
    g.attrs["nominal_index"] = family.nominal_index
    _put(g, "origin", np.asarray(family.origin, dtype=str), "-")
    _put(g, "case_names", np.asarray(family.case_names, dtype=str), "-")
    if family.is_rational:
        _put(g, "num", family.num, "coefficients of s^k")
        _put(g, "den", family.den, "coefficients of s^k")
    else:
        _put(g, "frd_frequency_rad_s", family.frd_frequency_rad_s, "rad/s")
        _put(g, "frd_response", family.frd_response, "plant units", description="complex P_i(jw), rows: plants")


def _read_family(group) -> PlantFamily:
    g = group["family"]
    origin, names = np.array(texts(g["origin"]), dtype=str), texts(g["case_names"])
    nominal = int(g.attrs["nominal_index"])
    if "num" in g:
        return PlantFamily(_floats(g["num"]), _floats(g["den"]), nominal, origin, case_names=names)
    return PlantFamily(None, None, nominal, origin, _floats(g["frd_frequency_rad_s"]), _floats(g["frd_response"]),
                       case_names=names)


# --------------------------------------------------------------------------- the whole file
def fill_qft(f, result: QftResult):
    """The whole ``qft.h5`` layout of ``result`` into an open file.

    Parameters
    ----------
    f : h5py.File
        The artefact, open for writing (root attributes, groups and datasets are added to it).
    result : QftResult
        The design to write.
    """
    a = result.analysis
    w = a.frequency_rad_s
    f.attrs["all_specs_met"] = result.all_specs_met  # the controller that runs (sampled if asked)
    f.attrs["continuous_specs_met"] = a.all_specs_met
    f.attrs["wall_time_s"] = result.wall_time_s
    specs = f.create_group("specs")
    _put(specs, "frequency_rad_s", w, "rad/s")
    for req in result.requirements:
        mag = np.where(req.applies(w), 20 * np.log10(req.weight.magnitude(w)), np.nan)
        _put(specs, f"{req.name}_db", mag, "dB", description=f"bound of the {req.kind} spec (nan outside its range)")
    if result.tracking is not None:
        on = result.tracking.applies(w)
        _put(specs, "tracking_lower_db", np.where(on, 20 * np.log10(result.tracking.lower(w)), np.nan), "dB")
        _put(specs, "tracking_upper_db", np.where(on, 20 * np.log10(result.tracking.upper(w)), np.nan), "dB")

    template = result.template
    _put(f, "design_frequency_rad_s", template.frequency_rad_s, "rad/s")
    tg = f.create_group("templates")
    tg.attrs["nominal_index"] = template.nominal_index
    _put(tg, "frequency_rad_s", template.frequency_rad_s, "rad/s")
    _put(tg, "magnitude_db", template.magnitude_db, "dB", description="rows: design frequencies; columns: plants")
    _put(tg, "phase_deg", template.phase_deg, "deg")
    _put(tg, "origin", np.asarray(template.origin, dtype=str), "-")
    _put(tg, "response", template.response, "plant units", description="complex P_i(jw_k), as magnitude_db")

    bg = f.create_group("bounds")
    bg.attrs["description"] = ("forbidden intervals (low_db, high_db) of |L_0| at each design frequency "
                               "and nominal-loop phase; nan-padded; -inf/+inf one-sided")
    composite = result.bounds.composite
    _put(bg, "frequency_rad_s", composite.frequency_rad_s, "rad/s")
    _put(bg, "phase_deg", composite.phase_deg[0], "deg")
    for name, b in list(result.bounds.per_spec.items()) + [("composite", composite)]:
        g = bg.create_group(name)
        _put(g, "low_db", b.low_db, "dB")
        _put(g, "high_db", b.high_db, "dB")
    mg = bg.create_group("design_margin_db")
    mg.attrs["description"] = "margin of the nominal loop from each bound at the design frequencies"
    for name, m in result.bound_margins_db.items():
        _put(mg, name, m, "dB")

    put_transfer_function(f.create_group("controller"), result.controller, result.controller_discrete)
    put_transfer_function(f.create_group("prefilter"), result.prefilter, result.prefilter_discrete)
    if result.search is not None:
        cg = f["controller"]
        cg.attrs["search_rounds"] = result.search.rounds
        cg.attrs["search_converged"] = result.search.converged
        cg.attrs["search_wall_time_s"] = result.search.wall_time_s
        cg.attrs["search_added_plants"] = result.search.added_plants
        _put(cg, "search_starts_cost_db", np.asarray(result.search.starts_cost_db, dtype=float), "dB",
             description="each start's cost (noise-band or high-frequency gain) after its first global search")

    an = f.create_group("analysis")
    an.attrs["all_specs_met"] = a.all_specs_met
    an.attrs["plants"] = a.plants
    _put(an, "parameter_names", np.array(a.parameter_names, dtype=str), "-",
         description="the box's parameters where the rows are a worst case over it (empty: on the plants)")
    for key, value in vars(a.metrics).items():
        an.attrs[key] = np.asarray(value, dtype=float)
    _write_table(an, a.rows)
    _put(an, "frequency_rad_s", w, "rad/s")
    _write_margins(an, a.margins)
    _put(an, "closed_loop_min_db", a.closed_loop_min_db, "dB", description="min over plants of |F T_i|")
    _put(an, "closed_loop_max_db", a.closed_loop_max_db, "dB", description="max over plants of |F T_i|")
    _put(an, "time_s", a.time_s, "s")
    _put(an, "step_min", a.step_min, "-", description="min over plants of the unit-step response")
    _put(an, "step_max", a.step_max, "-")
    _put(an, "step_lower", a.step_lower, "-", description="unit-step response of T_L")
    _put(an, "step_upper", a.step_upper, "-", description="unit-step response of T_U")
    _put(an, "max_real_pole", a.max_real_pole, "1/s", description="largest closed-loop pole real part per plant")
    _write_family(an, result.analysis_family)
    if result.sampled is not None:
        sampled = result.sampled
        sg = an.create_group("sampled")
        sg.attrs["all_specs_met"] = sampled.all_specs_met
        sg.attrs["broken"] = ", ".join(sampled.broken)
        sg.attrs["sample_time_s"] = result.controller_discrete.sample_time_s
        _write_table(sg, sampled.rows)
        _put(sg, "max_pole_magnitude", sampled.max_pole_magnitude, "-")
        noise = sampled.noise_band
        sg.attrs["noise_band_gain_db"] = float(noise.gain_db)
        sg.attrs["noise_band_peak_rad_s"] = float(noise.frequency_rad_s)
        sg.attrs["noise_band_rad_s"] = np.asarray(noise.band_rad_s, dtype=float)
        _put(sg, "frequency_rad_s", sampled.frequency_rad_s, "rad/s", description="the analysis grid below Nyquist")
        _write_margins(sg, sampled.margins)


def _read_bounds(bg, requirements, tracking) -> BoundSet:
    w = _floats(bg["frequency_rad_s"])
    phase = np.broadcast_to(_floats(bg["phase_deg"]), (w.size, bg["phase_deg"].shape[0]))

    def bound(name):
        return Bound(name, w, phase, _floats(bg[name]["low_db"]), _floats(bg[name]["high_db"]))

    # In the order the specs were bounded: the requirements, then tracking.
    order = [r.name for r in requirements] + (["tracking"] if tracking is not None else [])
    return BoundSet({name: bound(name) for name in order if name in bg and name not in _BOUNDS_OTHER},
                    bound("composite"))


def read_qft_group(f, spec) -> QftResult:
    """Read ``qft.h5`` (opened and checked) back into a :class:`QftResult`.

    Parameters
    ----------
    f : h5py.File
        A ``qft_design`` artefact, open for reading and checked (kind and schema version).
    spec : CaseSpec
        The resolved case the artefact stores (its ``spec_yaml``); its ``qft`` section rebuilds
        the requirements and the tracking spec.
    """
    from hydrosize.qft.design import build_requirements

    requirements, tracking = build_requirements(spec.qft)
    tg = f["templates"]
    template = Template(_floats(tg["frequency_rad_s"]), _floats(tg["response"]), int(tg.attrs["nominal_index"]),
                        np.array(texts(tg["origin"]), dtype=str))
    bounds = _read_bounds(f["bounds"], requirements, tracking)
    margins_db = {name: _floats(f["bounds/design_margin_db"][name]) for name in bounds.per_spec}

    cg = f["controller"]
    search = None
    if "search_rounds" in cg.attrs:
        search = SearchSummary(int(cg.attrs["search_rounds"]), bool(cg.attrs["search_converged"]),
                               float(cg.attrs["search_wall_time_s"]), int(cg.attrs["search_added_plants"]),
                               tuple(float(v) for v in _floats(cg["search_starts_cost_db"])))

    an = f["analysis"]
    w = _floats(an["frequency_rad_s"])
    rows = _read_table(an)
    metric = {field.name: an.attrs[field.name] for field in fields(LoopMetrics)}
    metrics = LoopMetrics(
        crossover_rad_s=float(metric["crossover_rad_s"]),
        crossover_range_rad_s=tuple(float(v) for v in metric["crossover_range_rad_s"]),
        gain_margin_db=float(metric["gain_margin_db"]), phase_margin_deg=float(metric["phase_margin_deg"]),
        worst_gain_margin_db=float(metric["worst_gain_margin_db"]),
        worst_phase_margin_deg=float(metric["worst_phase_margin_deg"]),
        robust_stability_peak_db=float(metric["robust_stability_peak_db"]), hf_gain_db=float(metric["hf_gain_db"]),
        relative_degree=int(metric["relative_degree"]), noise_band_gain_db=float(metric["noise_band_gain_db"]),
        noise_band_peak_rad_s=float(metric["noise_band_peak_rad_s"]),
        noise_band_rad_s=tuple(float(v) for v in metric["noise_band_rad_s"]))
    analysis = Analysis(rows, _read_margins(an, w, rows), metrics, w, *(_floats(an[name]) for name in (
        "closed_loop_min_db", "closed_loop_max_db", "time_s", "step_min", "step_max", "step_lower", "step_upper",
        "max_real_pole")), int(an.attrs["plants"]), tuple(texts(an["parameter_names"])))

    sampled = None
    if "sampled" in an:
        sg = an["sampled"]
        sampled_rows = _read_table(sg)
        sampled_w = _floats(sg["frequency_rad_s"])
        broken = text(sg.attrs["broken"])
        noise = NoiseBandGain(float(sg.attrs["noise_band_gain_db"]), float(sg.attrs["noise_band_peak_rad_s"]),
                              tuple(float(v) for v in sg.attrs["noise_band_rad_s"]))
        sampled = SampledAnalysis(sampled_rows, _read_margins(sg, sampled_w, sampled_rows), sampled_w,
                                  _floats(sg["max_pole_magnitude"]), broken.split(", ") if broken else [], noise)

    controller, controller_discrete = read_transfer_function(cg)
    prefilter, prefilter_discrete = read_transfer_function(f["prefilter"])
    return QftResult(spec, _read_family(an), requirements, tracking, template, bounds, controller, prefilter,
                     search, margins_db, analysis, controller_discrete, prefilter_discrete, sampled,
                     float(f.attrs["wall_time_s"]))
