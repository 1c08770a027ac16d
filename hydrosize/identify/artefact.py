"""The ``identify.h5`` layout (``kind="identification"``) and the plant family
the QFT stage reads from it.

``cases/<case>/``: the record ``t``, ``u``, ``v``; the frequency response
``omega``, complex ``H``, ``coherence``, ``random_error``, ``window_lengths``
and the spectra ``G_uu``, ``G_yy``, ``G_uy``, ``n_averages``; the fit ``num``,
``den``, ``delay``, ``J``, ``fit_omega``, ``coefficients/{names, values,
cramer_rao, insensitivity, standard_error, on_edge, insensitive}``; the check ``tic``,
``v_predicted``; the ``flags``. ``family/``: stacked ``num``, ``den`` and
``case_names``, the same per member in ``family/<case>/{num, den}``,
``ranges/<coefficient>`` = [min, max], ``flagged_cases``, ``excluded_cases``.
"""
from __future__ import annotations

import numpy as np

from hydrosize.artefacts import open_artefact, put_dataset, put_texts, text, texts
from hydrosize.errors import UserError
from hydrosize.identify.experiments import ExperimentRecord
from hydrosize.identify.fit import TimeDomainCheck, TransferFunctionFit
from hydrosize.identify.frf import FrequencyResponse
from hydrosize.identify.result import CaseIdentification, IdentificationResult
from hydrosize.lti import PlantFamily

__all__ = ["OPTIONAL_SETTINGS", "fill_identification", "read_case", "read_family", "read_identification",
           "write_case", "write_family"]

# Record settings a measured file may not give: stored as NaN, read back as None.
OPTIONAL_SETTINGS = ("attached_mass_kg", "amplitude_v", "negative_amplitude_v")


def write_case(group, case: CaseIdentification):
    """One case's record, frequency response, fit, check and flags into ``group``.

    Parameters
    ----------
    group : h5py.Group
        The case's empty group (``cases/<case>``), open for writing.
    case : CaseIdentification
        The case; only its record and flags are written when it has no frequency response.
    """
    record = case.record
    group.attrs["source"] = record.source
    for key in OPTIONAL_SETTINGS:
        value = getattr(record, key)
        group.attrs[key] = np.nan if value is None else float(value)
    group.attrs["error"] = record.error
    group.attrs["flagged"] = bool(case.flags)
    put_texts(group, "flags", case.flags)
    for name, data, units in (("t", record.t_s, "s"), ("u", record.u_v, "V"), ("v", record.v_m_s, "m/s")):
        put_dataset(group, name, data, units, compress=True)
    if case.frf is None:
        return
    frf, fit, check = case.frf, case.fit, case.check
    put_dataset(group, "omega", frf.omega_rad_s, "rad/s")
    put_dataset(group, "H", frf.H, "m/s per V", estimator="H1, composite of windows (docs/identify.md)")
    put_dataset(group, "coherence", frf.coherence, "1")
    put_dataset(group, "random_error", frf.random_error, "1", formula="sqrt(1-g2)/(|g| sqrt(2 n_d))")
    put_dataset(group, "window_lengths", frf.window_lengths_s, "s")
    put_dataset(group, "G_uu", frf.G_uu, "V^2 per rad/s", meaning="composite one-sided input spectrum")
    put_dataset(group, "G_yy", frf.G_yy, "(m/s)^2 per rad/s", meaning="composite one-sided output spectrum")
    put_dataset(group, "G_uy", frf.G_uy, "V m/s per rad/s", meaning="composite one-sided cross spectrum")
    put_dataset(group, "n_averages", frf.n_averages, "1", meaning="effective independent averages")
    put_dataset(group, "num", fit.num, "per coefficient: m/s/V * s^k", order="highest power first")
    put_dataset(group, "den", fit.den, "per coefficient: s^k", order="highest power first")
    put_dataset(group, "delay", fit.delay_s, "s")
    put_dataset(group, "J", fit.cost, "1", definition="(20/n) sum W_g [dB^2 + 0.01745 deg^2]")
    put_dataset(group, "tic", check.tic, "1", definition="rms(y - y_hat)/(rms y + rms y_hat), means removed")
    put_dataset(group, "fit_omega", fit.omega_rad_s, "rad/s")
    group.attrs["fit_band_rad_s"] = np.asarray(fit.band_rad_s, dtype=float)
    group.attrs["fit_success"] = bool(fit.success)
    group.attrs["fit_message"] = fit.message
    # The check removed the means; the artefact holds the velocity a user compares with v.
    put_dataset(group, "v_predicted", check.y_hat + record.v_m_s.mean(), "m/s", compress=True)
    coefficients = group.create_group("coefficients")
    put_texts(coefficients, "names", fit.names)
    put_dataset(coefficients, "values", fit.values, "per coefficient (see names)")
    put_dataset(coefficients, "cramer_rao", fit.cramer_rao, "per coefficient",
                definition="sqrt(diag(H^-1)), H = 2 Jr^T Jr")
    put_dataset(coefficients, "insensitivity", fit.insensitivity, "per coefficient", definition="1/sqrt(diag(H))")
    put_dataset(coefficients, "standard_error", fit.standard_error, "per coefficient",
                definition="from the record's residual spectrum through the estimate and the fit's linearisation")
    put_dataset(coefficients, "on_edge", fit.on_edge.astype(np.int8), "1", meaning="1: on the search box's edge")
    put_dataset(coefficients, "insensitive", fit.insensitive.astype(np.int8), "1",
                meaning="1: not determined (95 % interval wider than max_interval_percent, or on the edge)")


def read_case(name: str, group) -> CaseIdentification:
    """A case written by :func:`write_case`.

    Parameters
    ----------
    name : str
        The case name (the group's name under ``cases/``), given to its record.
    group : h5py.Group
        The case's group, open for reading.
    """
    attrs = group.attrs
    settings = {key: None if np.isnan(attrs[key]) else float(attrs[key]) for key in OPTIONAL_SETTINGS}
    record = ExperimentRecord(name, group["t"][()], group["u"][()], group["v"][()], **settings,
                              source=text(attrs["source"]), error=text(attrs["error"]))
    flags = texts(group["flags"])
    if "omega" not in group:
        return CaseIdentification(record, flags=flags)
    frf = FrequencyResponse(
        omega_rad_s=group["omega"][()], H=group["H"][()], coherence=group["coherence"][()],
        random_error=group["random_error"][()], G_uu=group["G_uu"][()], G_yy=group["G_yy"][()],
        G_uy=group["G_uy"][()], n_averages=group["n_averages"][()], window_lengths_s=group["window_lengths"][()])
    coefficients = group["coefficients"]
    fit_omega = group["fit_omega"][()]
    fit = TransferFunctionFit(
        num=group["num"][()], den=group["den"][()], delay_s=float(group["delay"][()]), cost=float(group["J"][()]),
        names=texts(coefficients["names"]), values=coefficients["values"][()],
        cramer_rao=coefficients["cramer_rao"][()], insensitivity=coefficients["insensitivity"][()],
        insensitive=coefficients["insensitive"][()].astype(bool), omega_rad_s=fit_omega, n_points=fit_omega.size,
        standard_error=coefficients["standard_error"][()], on_edge=coefficients["on_edge"][()].astype(bool),
        success=bool(attrs["fit_success"]), message=text(attrs["fit_message"]),
        band_rad_s=tuple(float(w) for w in attrs["fit_band_rad_s"]))
    offset = record.v_m_s.mean()
    check = TimeDomainCheck(t_s=record.t_s, y=record.v_m_s - offset, y_hat=group["v_predicted"][()] - offset,
                            tic=float(group["tic"][()]))
    return CaseIdentification(record, frf, fit, check, flags)


def write_family(group, family: PlantFamily):
    """The family's members (stacked and per case), coefficient ranges, flagged and excluded cases.

    Parameters
    ----------
    group : h5py.Group
        The empty ``family`` group, open for writing.
    family : PlantFamily
        The identified family (m/s per V, highest power first).
    """
    group.attrs["description"] = ("the discrete set of fitted plants (m/s per V), highest power first; "
                                  "ranges as Tables 6.1/6.2")
    put_texts(group, "case_names", family.case_names)
    put_dataset(group, "num", family.num, "m/s/V * s^k")
    put_dataset(group, "den", family.den, "s^k")
    for name, num, den in zip(family.case_names, family.num, family.den):
        member = group.create_group(name)
        put_dataset(member, "num", num, "m/s/V * s^k")
        put_dataset(member, "den", den, "s^k")
    ranges = group.create_group("ranges")
    for name, (low, high) in family.ranges.items():
        put_dataset(ranges, name, np.array([low, high]), "per coefficient", meaning="[min, max]")
    put_texts(group, "flagged_cases", list(family.flagged))
    put_texts(group, "excluded_cases", family.excluded)


def fill_identification(f, result: IdentificationResult):
    """The whole ``identify.h5`` layout.

    Parameters
    ----------
    f : h5py.File
        The artefact, open for writing (root attributes, ``cases/`` and ``family/`` are added to it).
    result : IdentificationResult
        The identification to write.
    """
    f.attrs.update({"source": result.source, "wall_time_s": result.wall_time_s, "n_cases": len(result.cases),
                    "model": "(b_m s^m + ... + b_0)/(s^n + ... + a_0) * exp(-s delay)", "H_units": "m/s per V"})
    # Creation order kept, so a read-back lists the cases in experiment order, not by name.
    cases = f.create_group("cases", track_order=True)
    for case in result.cases:
        write_case(cases.create_group(case.name), case)
    write_family(f.create_group("family"), result.family)


def read_identification(f, spec) -> IdentificationResult:
    """Read ``identify.h5`` (opened and checked) back, every case and the family as written.

    Parameters
    ----------
    f : h5py.File
        An ``identification`` artefact, open for reading and checked (kind and schema version).
    spec : CaseSpec
        The resolved case the artefact stores (its ``spec_yaml``), kept as the result's ``spec``.
    """
    cases = [read_case(name, group) for name, group in f["cases"].items()]
    g = f["family"]
    names = texts(g["case_names"])
    reasons = {c.name: c.flags for c in cases}
    family = PlantFamily(num=g["num"][()], den=g["den"][()], nominal_index=0,
                         origin=np.array(["identified"] * len(names)), case_names=names,
                         flagged={name: reasons[name] for name in texts(g["flagged_cases"])},
                         excluded=texts(g["excluded_cases"]))
    return IdentificationResult(cases, family, text(f.attrs["source"]), float(f.attrs["wall_time_s"]), spec)


def read_family(source, *, skip_flagged: bool = True) -> PlantFamily:
    """The plant family of an identification, as the QFT stage takes it.

    Parameters
    ----------
    source : path-like or IdentificationResult
        An ``identify.h5``, or the result in memory (a chain's: the same family as
        its artefact would give).
    skip_flagged : bool
        Leave out the flagged members (``family/flagged_cases``; they are added to
        ``excluded``).

    Returns
    -------
    PlantFamily
        The members in the artefact's row order, with their ``case_names``
        (m/s per V, highest power first). The nominal is the case that the
        ``family/`` attribute ``nominal`` names, else the first member in
        name order.

    Raises
    ------
    UserError
        Missing file, another kind, no family, no usable member, or a
        ``nominal`` that names no usable member; the message names the file.
    """
    if isinstance(source, IdentificationResult):
        family = source.family
        return _usable_family(f"the identification of {source.spec.name or 'the case'}", list(family.case_names),
                              np.asarray(family.num), np.asarray(family.den), list(family.flagged),
                              list(family.excluded), None, dict(family.flagged), skip_flagged)
    path = source
    with open_artefact(path, IdentificationResult.KIND) as f:
        if "family" not in f or "case_names" not in f["family"]:
            raise UserError(f"{path}: no family/ group with case_names; write it with hydrosize identify")
        g = f["family"]
        _check_family_layout(path, g)
        names, num, den = texts(g["case_names"]), g["num"][()], g["den"][()]
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise UserError(f"{path}: family/num or family/den holds a NaN or an infinity; a damaged artefact "
                            f"(write it again with hydrosize identify)")
        flagged = texts(g["flagged_cases"])
        excluded = texts(g["excluded_cases"])
        nominal = text(g.attrs["nominal"]) if "nominal" in g.attrs else None
        reasons = {name: texts(f[f"cases/{name}/flags"]) for name in flagged if f"cases/{name}/flags" in f}
    return _usable_family(str(path), names, num, den, flagged, excluded, nominal, reasons, skip_flagged)


def _check_family_layout(path, g):
    """Refuse a ``family/`` group not laid out as :func:`write_family` writes it: the one part of an
    identify.h5 the QFT design reads, so a damage there cannot reach its output."""
    import h5py

    def is_text(name):
        item = g.get(name)
        return isinstance(item, h5py.Dataset) and item.ndim == 1 and h5py.check_string_dtype(item.dtype) is not None

    for name in ("case_names", "flagged_cases", "excluded_cases"):
        if not is_text(name):
            raise UserError(f"{path}: family/{name} is not a list of names; a damaged artefact (write it again "
                            f"with hydrosize identify)")
    rows = g["case_names"].shape[0]
    for name in ("num", "den"):
        item = g.get(name)
        if not (isinstance(item, h5py.Dataset) and item.ndim == 2 and item.shape[0] == rows
                and item.dtype.kind in "fiu"):
            shape = getattr(item, "shape", None)
            raise UserError(f"{path}: family/{name} has shape {shape}, not one row of coefficients per case "
                            f"({rows}); a damaged artefact (write it again with hydrosize identify)")


def _usable_family(where, names, num, den, flagged, excluded, nominal, reasons, skip_flagged) -> PlantFamily:
    skipped = set(flagged) if skip_flagged else set()
    keep = [i for i, name in enumerate(names) if name not in skipped]
    members = [names[i] for i in keep]
    if not members:
        raise UserError(f"{where}: no usable plant in family/: "
                        + (f"every member is flagged ({', '.join(names)})" if names else "no case was fitted")
                        + "; see the flags under cases/ (docs/identify.md)")
    if nominal is not None and nominal not in members:
        raise UserError(f"{where}: family/ attribute nominal {nominal!r} is not one of the usable members "
                        f"({', '.join(members)})")
    nominal_index = members.index(nominal if nominal is not None else min(members))
    return PlantFamily(num=num[keep], den=den[keep], nominal_index=nominal_index,
                       origin=np.array(["identified"] * len(members)), case_names=members, flagged=reasons,
                       excluded=excluded + [name for name in names if name in skipped])
