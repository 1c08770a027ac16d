"""What every artefact shares: atomic writes, provenance, the kind and version
check, one dataset helper, the resolved spec read back, and the base of every
stage's result.

Every artefact has the root attributes ``kind``, ``schema_version``,
``hydrosize_version``, ``created_utc``, ``spec_yaml`` (the resolved spec)
and ``spec_sha256``; every dataset has a ``units`` attribute. Each stage
owns its layout (``<stage>/artefact.py``) and its figures (``<stage>/plots.py``);
its result (a :class:`StageResult`) has ``write(path)``, ``read(path)``
returning the same type, and ``plot(name)`` returning a matplotlib Figure.
"""
from __future__ import annotations

import hashlib
from abc import ABC, abstractmethod
import os
import tempfile
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import ClassVar

import h5py
import numpy as np

from hydrosize import __version__
from hydrosize.errors import UserError

ARTEFACT_SCHEMA_VERSION = 1

# Root attributes that say when and by what a file was made, not what it holds.
PROVENANCE_ONLY = ("created_utc", "hydrosize_version")


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; move it onto ``path`` only if
    the block finishes, so an interrupted write never leaves a half file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(handle)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def provenance(kind: str, spec_yaml: str) -> dict:
    """The root attributes every artefact carries."""
    return {
        "kind": kind,
        "schema_version": ARTEFACT_SCHEMA_VERSION,
        "hydrosize_version": __version__,
        "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "spec_yaml": spec_yaml,
        "spec_sha256": hashlib.sha256(spec_yaml.encode("utf-8")).hexdigest(),
    }


def write_artefact(path, kind: str, spec_yaml: str, fill, extra_attrs=None) -> Path:
    """Write an HDF5 artefact atomically: provenance, ``extra_attrs``, then ``fill(file)``.

    Parameters
    ----------
    path : path-like
    kind : str
        The artefact kind (``simulation``, ``optimization``, ...).
    spec_yaml : str
        The resolved spec as YAML text.
    fill : callable
        ``fill(h5py.File)`` writes the stage's own layout.
    extra_attrs : dict, optional
        More root attributes (the pipeline's hashes).

    Returns
    -------
    Path
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(provenance(kind, spec_yaml))
            f.attrs.update(extra_attrs or {})
            fill(f)
    return path


def open_artefact(path, kind: str) -> h5py.File:
    """Open an artefact for reading, checking that it is of ``kind`` and of a
    schema version this hydrosize reads; raise :class:`UserError` otherwise."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: artefact not found")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise UserError(f"{path}: not an HDF5 file") from None
    found = f.attrs.get("kind")
    version = f.attrs.get("schema_version")
    if found != kind:
        f.close()
        raise UserError(f"{path}: expected a '{kind}' artefact, found kind={found!r}")
    if version != ARTEFACT_SCHEMA_VERSION:
        f.close()
        raise UserError(f"{path}: artefact schema_version {version!r} is not supported "
                        f"(this hydrosize reads {ARTEFACT_SCHEMA_VERSION})")
    return f


def put_dataset(group, name, data, units, compress: bool = False, **attrs):
    """Create dataset ``name`` with its ``units`` (and any other attributes);
    text arrays are stored as HDF5 strings, long series gzip-compressed."""
    data = np.asarray(data)
    if data.dtype.kind in "UO":
        data = np.array([str(v) for v in data.ravel()], dtype=h5py.string_dtype()).reshape(data.shape)
    options = {"compression": "gzip", "shuffle": True} if compress and data.ndim and data.size > 1 else {}
    dataset = group.create_dataset(name, data=data, **options)
    dataset.attrs["units"] = units
    dataset.attrs.update(attrs)
    return dataset


def text(value) -> str:
    """An HDF5 string attribute or element as ``str``."""
    return value.decode() if isinstance(value, bytes) else str(value)


def texts(dataset) -> list:
    """An HDF5 string dataset as a list of ``str``."""
    return [text(v) for v in np.atleast_1d(dataset[()])]


def read_spec(f):
    """The resolved :class:`~hydrosize.specs.CaseSpec` an artefact was written from."""
    import warnings

    from pydantic import ValidationError

    from hydrosize.specs import CaseSpec, SpecDeprecationWarning, format_validation_error, parse_yaml_text

    source = f"{f.filename} (spec_yaml)"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpecDeprecationWarning)
        try:
            return CaseSpec.model_validate(parse_yaml_text(text(f.attrs["spec_yaml"]), source))
        except ValidationError as error:
            raise UserError(format_validation_error(error, source)) from None


def contents(path, ignore_attrs=PROVENANCE_ONLY, timings: bool = True) -> dict:
    """Every attribute and dataset of an artefact, flattened to ``{"/group/name": value}``.

    Two artefacts hold the same thing when their contents are equal
    (:func:`same_contents`); attributes named in ``ignore_attrs`` are left out
    (by default when and by which version it was made), and with
    ``timings=False`` also the wall times (attributes ending ``wall_time_s``),
    which measure the machine, not the result.
    """
    out = {}

    def visit(name, obj):
        prefix = "/" + name if name else ""
        for key, value in obj.attrs.items():
            if key not in ignore_attrs and (timings or not key.endswith("wall_time_s")):
                out[f"{prefix}@{key}"] = value
        if isinstance(obj, h5py.Dataset):
            out[prefix] = obj[()]

    with h5py.File(path, "r") as f:
        visit("", f)
        f.visititems(visit)
    return out


def same_contents(path_a, path_b, ignore_attrs=PROVENANCE_ONLY, timings: bool = True) -> list:
    """The keys at which two artefacts differ (empty: the same contents); see :func:`contents`."""
    a, b = contents(path_a, ignore_attrs, timings), contents(path_b, ignore_attrs, timings)
    differ = sorted(set(a) ^ set(b))
    for key in sorted(set(a) & set(b)):
        x, y = np.asarray(a[key]), np.asarray(b[key])
        if x.shape != y.shape or x.dtype.kind != y.dtype.kind:
            differ.append(key)
        elif x.dtype.kind in "fc":
            if not np.array_equal(x, y, equal_nan=True):
                differ.append(key)
        elif not np.array_equal(x, y):
            differ.append(key)
    return differ


def save_figure(figure, path) -> Path:
    """Save a matplotlib Figure as PNG atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=110, format="png")
    return path


class StageResult(ABC):
    """The base of every stage's result.

    A subclass sets :attr:`KIND`, carries its resolved ``spec`` and implements
    ``_fill(file)`` (its layout), ``_from_file(file, spec)`` (a classmethod
    that reads it back), ``figure_names()``, ``_figure(name)``, ``summary()``
    (console lines, the headline first), ``metrics()`` (a sweep's columns)
    and ``report_lines()`` (Markdown); ``failures()`` where a run can fail
    in part.
    """

    KIND: ClassVar[str] = ""
    #: True for a run stopped before its end (saved so it can be resumed).
    incomplete: ClassVar[bool] = False

    @abstractmethod
    def summary(self) -> list:
        """Console lines, the headline first."""

    @abstractmethod
    def _fill(self, f):
        """Write this kind's layout into the open file ``f``."""

    @classmethod
    @abstractmethod
    def _from_file(cls, f, spec):
        """Read this kind's layout back from the open, checked file ``f``."""

    @abstractmethod
    def _figure(self, name):
        """Draw figure ``name`` (one of :meth:`figure_names`)."""

    def failures(self) -> list:
        """What failed, one line each; the command line prints them and exits 1."""
        return []

    def metrics(self) -> dict:
        """Key numbers by name with their unit in the name: a sweep's summary columns."""
        return {}

    def report_lines(self) -> list:
        """Markdown lines for ``report.md``; default the summary as a list."""
        return [f"- {line}" for line in self.summary()]

    def write(self, path, extra_attrs=None) -> Path:
        """Write this result's artefact atomically and return its path.

        Parameters
        ----------
        path : path-like
        extra_attrs : dict, optional
            More root attributes (the pipeline's hashes).
        """
        return write_artefact(path, self.KIND, self._spec_yaml(), self._fill, extra_attrs)

    @classmethod
    def read(cls, path):
        """Read an artefact of this kind back into this type.

        Raises
        ------
        UserError
            Missing file, not HDF5, another kind or an unsupported version.
        """
        with open_artefact(path, cls.KIND) as f:
            return cls._from_file(f, read_spec(f))

    def plot(self, name=None):
        """One of :meth:`figure_names` (default the first) as a matplotlib ``Figure``."""
        names = self.figure_names()
        name = names[0] if name is None else name
        if name not in names:
            raise ValueError(f"figure {name!r}: one of {', '.join(map(repr, names))}")
        return self._figure(name)

    def figure_names(self) -> list:
        """The figures this result draws (``""``: the one main figure)."""
        return [""]

    def save_figures(self, artefact_path) -> list:
        """Every figure as ``<artefact stem>[_<name>].png`` beside the artefact; their paths."""
        artefact_path = Path(artefact_path)
        written = []
        for name in self.figure_names():
            stem = artefact_path.stem + (f"_{name}" if name else "")
            written.append(save_figure(self.plot(name), artefact_path.with_name(stem + ".png")))
        return written

    def _spec_yaml(self) -> str:
        return self.spec.to_yaml()


# --------------------------------------------------------------------------- legacy (moving into the stages)


# --------------------------------------------------------------------------- optimization
def write_optimization(path, sized, spec_yaml: str, extra_attrs=None) -> Path:
    """Write a ``kind='optimization'`` artefact atomically and return its path.

    Parameters
    ----------
    path : path-like
        Where to write (``runs/<case>/optimize.h5``).
    sized : hydrosize.optimize.sizing.ValveSizingResult
        The run, complete or interrupted.
    spec_yaml : str
        The resolved case spec as YAML text.
    extra_attrs : dict, optional
        More root attributes (the pipeline's hashes).

    Returns
    -------
    Path
    """
    path = Path(path)
    result, problem = sized.result, sized.problem
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(provenance("optimization", spec_yaml))
            f.attrs.update(extra_attrs or {})
            f.attrs.update({
                "best_objective": result.fun, "baseline_objective": sized.baseline_objective,
                "objective_units": "m/s^3", "objective": "weighted mean RMS jerk over the loads",
                "nfev": result.nfev, "ncalls": result.ncalls, "nit": result.nit,
                "wall_time_s": result.wall_time_s, "method": result.method, "message": result.message,
                "success": bool(result.success), "incomplete": bool(result.incomplete),
            })
            names = np.array(problem.names, dtype=h5py.string_dtype())
            parameters = f.create_group("parameters")
            parameters.create_dataset("names", data=names)
            for key, values in (("best", result.x), ("baseline", sized.baseline_x),
                                ("lower", problem.lower), ("upper", problem.upper)):
                parameters.create_dataset(key, data=values).attrs["units"] = "per parameter (see names)"
            parameters.create_dataset("load_masses_kg", data=problem.masses_kg).attrs["units"] = "kg"
            parameters.create_dataset("load_weights", data=problem.weights).attrs["units"] = "1"
            history = f.create_group("history")
            history.attrs["description"] = "every evaluation in order; run = index into runs/"
            history.create_dataset("x", data=result.history_x, compression="gzip").attrs["units"] = "per parameter"
            history.create_dataset("objective", data=result.history_f, compression="gzip").attrs["units"] = "m/s^3"
            history.create_dataset("run", data=result.history_run, compression="gzip").attrs["units"] = "1"
            runs = f.create_group("runs")
            runs.attrs["description"] = ("stages in order: local Nelder-Mead runs and projection batches (MNM), "
                                         "the swarm and its polish (PSO)")
            runs.create_dataset("kind", data=np.array([r.kind for r in result.runs], dtype=h5py.string_dtype()))
            for key in ("start", "x"):
                data = np.array([getattr(r, key) for r in result.runs]).reshape(len(result.runs), len(problem.names))
                runs.create_dataset(key, data=data).attrs["units"] = "per parameter"
            runs.create_dataset("objective", data=np.array([r.fun for r in result.runs])).attrs["units"] = "m/s^3"
            runs.create_dataset("nfev", data=np.array([r.nfev for r in result.runs], int)).attrs["units"] = "1"
            runs.create_dataset("nit", data=np.array([r.nit for r in result.runs], int)).attrs["units"] = "1"
            runs.create_dataset("first_eval", data=np.array([r.first_eval for r in result.runs], int)).attrs["units"] = "1"
            signal_spec = sized.optimised_spec
            for group_name, simulation in (("baseline", sized.baseline_simulation),
                                           ("optimised", sized.optimised_simulation)):
                if simulation is None:  # it diverged
                    continue
                group = f.create_group(group_name)
                group.attrs["attached_mass_kg"] = float(problem.masses_kg[0])
                group.attrs["rms_jerk"] = simulation.rms_jerk
                group.attrs["configuration"] = simulation.configuration
                from hydrosize.simulation.artefact import write_series
                write_series(group, simulation)
    return path


def read_optimization_history(path):
    """The parameter names and the :class:`~hydrosize.optimize.OptimizeResult`
    stored in an optimization artefact (enough to resume it), and its spec hash.

    Returns
    -------
    names : tuple of str
    result : OptimizeResult
    spec_sha256 : str
    """
    from hydrosize.optimize import OptimizeResult, RunRecord

    with open_artefact(path, "optimization") as f:
        names = tuple(n.decode() if isinstance(n, bytes) else str(n) for n in f["parameters/names"][()])
        xs = np.asarray(f["history/x"]).reshape(-1, len(names))
        fs = np.asarray(f["history/objective"])
        run_index = np.asarray(f["history/run"])
        runs = []
        g = f["runs"]
        kinds = [k.decode() if isinstance(k, bytes) else str(k) for k in g["kind"][()]]
        for i, kind in enumerate(kinds):
            first = int(g["first_eval"][i])
            last = int(g["first_eval"][i + 1]) if i + 1 < len(kinds) else fs.size
            runs.append(RunRecord(kind=kind, start=np.asarray(g["start"][i]), x=np.asarray(g["x"][i]),
                                  fun=float(g["objective"][i]), nit=int(g["nit"][i]), first_eval=first,
                                  history=fs[first:last]))
        result = OptimizeResult(
            x=np.asarray(f["parameters/best"]), fun=float(f.attrs["best_objective"]), nfev=int(f.attrs["nfev"]),
            nit=int(f.attrs["nit"]), success=bool(f.attrs["success"]), message=str(f.attrs["message"]),
            method=str(f.attrs["method"]), runs=runs, history_x=xs, history_f=fs, history_run=run_index,
            incomplete=bool(f.attrs["incomplete"]), wall_time_s=float(f.attrs["wall_time_s"]),
            ncalls=int(f.attrs["ncalls"]))
        return names, result, str(f.attrs["spec_sha256"])


# --------------------------------------------------------------------------- operating map
def write_operating_map(path, maps, specs) -> Path:
    """Write a ``kind='operating_map'`` artefact: one group per circuit.

    Parameters
    ----------
    path : path-like
        Where to write.
    maps : list of hydrosize.opmap.OperatingMap
        The maps, one per circuit.
    specs : list of CaseSpec
        The circuits' specs, in the same order.

    Returns
    -------
    Path
    """
    path = Path(path)
    joined = "---\n".join(spec.to_yaml() for spec in specs)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(provenance("operating_map", joined))
            f.attrs["method"] = ("open loop: constant command u = v_ref A / k_pmp from rest (A_a extending, A_b retracting); "
                                 "oscillation = sqrt(2) x RMS of v about a quadratic trend over the holding window")
            for operating_map, spec in zip(maps, specs):
                g = f.create_group(operating_map.name)
                g.attrs["configuration"] = operating_map.configuration
                g.attrs["oscillation_fraction"] = operating_map.oscillation_fraction
                g.attrs["spec_yaml"] = spec.to_yaml()
                for name, unit in (("loads_kg", "kg"), ("velocities_m_s", "m/s"), ("oscillation_m_s", "m/s"),
                                   ("rms_jerk_m_s3", "m/s^3"), ("mean_velocity_m_s", "m/s"),
                                   ("oscillates", "1"), ("failed", "1")):
                    g.create_dataset(name, data=getattr(operating_map, name)).attrs["units"] = unit
    return path


# --------------------------------------------------------------------------- closed loop
_RUN_SERIES = {"t": "s", "reference": "m/s", "filtered_reference": "m/s", "v": "m/s", "x": "m", "error": "m/s",
               "command": "V", "saturated": "1", "p_A": "Pa", "p_B": "Pa", "jerk": "m/s^3",
               "lower": "m/s", "upper": "m/s"}


def write_closed_loop(path, result, spec_yaml: str, extra_attrs=None) -> Path:
    """Write a ``kind='closed_loop'`` artefact atomically.

    Parameters
    ----------
    path : path-like
        Where to write (``runs/<case>/closed_loop.h5``).
    result : hydrosize.closedloop.run.ClosedLoopResult
        The runs.
    spec_yaml : str
        The resolved case spec as YAML text.
    extra_attrs : dict, optional
        More root attributes (the pipeline's hashes).

    Returns
    -------
    Path
    """
    path = Path(path)
    table = result.table()
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(provenance("closed_loop", spec_yaml))
            f.attrs.update(extra_attrs or {})
            f.attrs["sample_rate_hz"] = result.sample_rate_hz
            f.attrs["wall_time_s"] = result.wall_time_s
            for name, system, sos in (("controller", result.controller, result.sos_controller),
                                      ("prefilter", result.prefilter, result.sos_prefilter)):
                g = f.create_group(name)
                g.attrs["gain"] = system.gain
                g.attrs["integrators"] = system.integrators
                g.attrs["form"] = "gain prod(s/z+1) prod(s^2/wn^2+2 zeta s/wn+1) / (s^i prod(s/p+1) ...)"
                for key in ("zeros_rad_s", "poles_rad_s"):
                    g.create_dataset(key, data=np.array(getattr(system, key), float)).attrs["units"] = "rad/s"
                for key in ("complex_zeros", "complex_poles"):
                    data = np.array(getattr(system, key), float).reshape(-1, 2)
                    g.create_dataset(key, data=data).attrs["units"] = "[rad/s, 1]: omega_n, zeta"
                g.create_dataset("sos", data=sos).attrs["units"] = "scipy second-order sections at sample_rate_hz"
            runs = f.create_group("runs")
            for run in result.runs:
                g = runs.create_group(run.name)
                g.attrs.update({"load_kg": run.load_kg, "reference_m_s": run.reference_step_m_s,
                                "direction": run.direction, "status": run.status, "message": run.message})
                g.attrs.update({k: v for k, v in run.metrics.items()})
                for name, unit in _RUN_SERIES.items():
                    data = getattr(run, name)
                    if data is not None:
                        g.create_dataset(name, data=data, compression="gzip", shuffle=True).attrs["units"] = unit
            metrics = f.create_group("metrics")
            metrics.attrs["description"] = "one row per run, in runs/ order"
            columns = sorted({k for row in table for k in row})
            for column in columns:
                values = [row.get(column, np.nan) for row in table]
                if all(isinstance(v, str) for v in values):
                    data = np.array(values, dtype=h5py.string_dtype())
                else:
                    data = np.array([float(v) for v in values])
                metrics.create_dataset(column, data=data)
    return path


# --------------------------------------------------------------------------- identification
def _dataset(group, name, data, units, **attrs):
    dataset = group.create_dataset(name, data=data)
    dataset.attrs["units"] = units
    dataset.attrs.update(attrs)
    return dataset


def _strings(values):
    return np.array([str(v) for v in values], dtype=h5py.string_dtype())


def write_identification(path, result, spec_yaml: str, extra_attrs=None) -> Path:
    """Write a ``kind='identification'`` artefact atomically and return its path.

    Layout: ``cases/<case>/`` (``t``, ``u``, ``v``, ``omega``, complex ``H``,
    ``coherence``, ``random_error``, fitted ``num``, ``den``, ``delay``, ``J``,
    ``tic``, ``v_predicted``, ``coefficients/{names,values,cramer_rao,
    insensitivity,insensitive}``, ``flags``) and ``family/`` (per case
    ``family/<case>/{num,den}``; stacked ``num``, ``den``, ``case_names``;
    ``ranges/<coefficient>`` = [min, max]; ``flagged_cases``, ``excluded_cases``).

    Parameters
    ----------
    path : path-like
        Where to write (``runs/<case>/identify.h5``).
    result : hydrosize.identify.pipeline.IdentificationResult
        The cases and the family.
    spec_yaml : str
        The resolved case spec as YAML text.
    extra_attrs : dict, optional
        More root attributes (the pipeline's hashes).

    Returns
    -------
    Path
    """
    path = Path(path)
    family = result.family
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(provenance("identification", spec_yaml))
            f.attrs.update(extra_attrs or {})
            f.attrs.update({"source": result.source, "wall_time_s": result.wall_time_s,
                            "n_cases": len(result.cases), "model": "(b_m s^m + ... + b_0)/(s^n + ... + a_0) * exp(-s delay)",
                            "H_units": "m/s per V"})
            cases = f.create_group("cases")
            for case in result.cases:
                g = cases.create_group(case.name)
                record = case.record
                g.attrs["source"] = record.source
                for key in ("attached_mass_kg", "amplitude_v", "negative_amplitude_v"):
                    value = getattr(record, key)
                    g.attrs[key] = np.nan if value is None else float(value)
                g.attrs["error"] = record.error
                g.attrs["flagged"] = bool(case.flags)
                g.create_dataset("flags", data=_strings(case.flags))
                for name, data, units in (("t", record.t_s, "s"), ("u", record.u_v, "V"), ("v", record.v_m_s, "m/s")):
                    g.create_dataset(name, data=data, compression="gzip", shuffle=True).attrs["units"] = units
                if case.frf is None:
                    continue
                frf, fit, check = case.frf, case.fit, case.check
                _dataset(g, "omega", frf.omega_rad_s, "rad/s")
                _dataset(g, "H", frf.H, "m/s per V", estimator="H1, composite of windows (docs/identify.md)")
                _dataset(g, "coherence", frf.coherence, "1")
                _dataset(g, "random_error", frf.random_error, "1", formula="sqrt(1-g2)/(|g| sqrt(2 n_d))")
                _dataset(g, "window_lengths", frf.window_lengths_s, "s")
                _dataset(g, "num", fit.num, "per coefficient: m/s/V * s^k", order="highest power first")
                _dataset(g, "den", fit.den, "per coefficient: s^k", order="highest power first")
                _dataset(g, "delay", fit.delay_s, "s")
                _dataset(g, "J", fit.cost, "1", definition="(20/n) sum W_g [dB^2 + 0.01745 deg^2]")
                _dataset(g, "tic", check.tic, "1", definition="rms(y - y_hat)/(rms y + rms y_hat), means removed")
                _dataset(g, "fit_omega", fit.omega_rad_s, "rad/s")
                g.create_dataset("v_predicted", data=check.y_hat + record.v_m_s.mean(), compression="gzip",
                                 shuffle=True).attrs["units"] = "m/s"
                c = g.create_group("coefficients")
                c.create_dataset("names", data=_strings(fit.names))
                _dataset(c, "values", fit.values, "per coefficient (see names)")
                _dataset(c, "cramer_rao", fit.cramer_rao, "per coefficient", definition="sqrt(diag(H^-1)), H = 2 Jr^T Jr")
                _dataset(c, "insensitivity", fit.insensitivity, "per coefficient", definition="1/sqrt(diag(H))")
                _dataset(c, "insensitive", fit.insensitive.astype(np.int8), "1", meaning="1: not determined by the band")
            fam = f.create_group("family")
            fam.attrs["description"] = ("the discrete set of fitted plants (m/s per V), highest power first; "
                                        "ranges as Tables 6.1/6.2")
            fam.create_dataset("case_names", data=_strings(family.case_names))
            _dataset(fam, "num", family.num, "m/s/V * s^k")
            _dataset(fam, "den", family.den, "s^k")
            for name, num, den in zip(family.case_names, family.num, family.den):
                member = fam.create_group(name)
                _dataset(member, "num", num, "m/s/V * s^k")
                _dataset(member, "den", den, "s^k")
            ranges = fam.create_group("ranges")
            for name, (low, high) in family.ranges.items():
                _dataset(ranges, name, np.array([low, high]), "per coefficient", meaning="[min, max]")
            fam.create_dataset("flagged_cases", data=_strings(family.flagged))
            fam.create_dataset("excluded_cases", data=_strings(family.excluded))
    return path


def read_family(path):
    """The plant family of an identification artefact as a list of
    :class:`control.TransferFunction`, and their case names.

    Returns
    -------
    plants : list of control.TransferFunction
    case_names : list of str
    """
    import control

    with open_artefact(path, "identification") as f:
        num, den = np.asarray(f["family/num"]), np.asarray(f["family/den"])
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["family/case_names"][()]]
    return [control.tf(n, d) for n, d in zip(num, den)], names
