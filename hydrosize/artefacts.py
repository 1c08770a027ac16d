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
import importlib
from abc import ABC, abstractmethod
import os
import socket
import tempfile
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import ClassVar

import h5py
import numpy as np

from hydrosize import __version__
from hydrosize.errors import UserError

__all__ = ["ARTEFACT_SCHEMA_VERSION", "PROVENANCE_ONLY", "atomic_path", "contents", "file_sha256",
           "handed_on_matches", "named", "open_artefact", "provenance", "put_dataset", "put_texts",
           "put_transfer_function", "read_spec", "read_transfer_function", "remove_stray_temporaries",
           "same_contents", "save_figure", "spec_from_yaml", "StageResult", "text", "texts",
           "write_artefact"]

# 2: every stage's artefact reads back into its result (spectra, fit settings,
# templates' responses, the analysed family, the controller's source were added).
ARTEFACT_SCHEMA_VERSION = 3

# Root attributes that say when and by what a file was made, not what it holds.
PROVENANCE_ONLY = ("created_utc", "hydrosize_version")


def _temp_prefix(path: Path, pid: int) -> str:
    # The host as well as the process: a folder shared between machines (NFS, containers on one
    # volume) sees other hosts' process ids, which say nothing here.
    return f".{path.name}.{pid}@{socket.gethostname()}."


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


def remove_stray_temporaries(path) -> list:
    """Remove the temporary files that writers of ``path`` killed outright
    (``kill -9``, a power cut) left beside it; return what was removed.

    A temporary's name carries its writer's process id and host
    (``.NAME.<pid>@<host>.<random>.tmp``): only this host's whose writer is gone are
    removed, so a concurrent writer's file (here or on another host) is left alone.
    """
    import glob

    path = Path(path)
    removed = []
    if not path.parent.is_dir():
        return removed
    host = socket.gethostname()
    for stray in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        writer, _, rest = stray.name[len(path.name) + 2:].partition("@")
        if writer.isdigit() and rest.startswith(f"{host}.") and not _process_alive(int(writer)):
            stray.unlink(missing_ok=True)
            removed.append(stray)
    return removed


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; move it onto ``path`` only if
    the block finishes, so an interrupted write never leaves a half file.

    The file gets the mode a plain ``open`` would give it (0666 less the
    umask; a temporary file alone would be 0600), and the temporaries of
    earlier writers of ``path`` that were killed outright are removed first.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stray_temporaries(path)
    handle, tmp = tempfile.mkstemp(prefix=_temp_prefix(path, os.getpid()), suffix=".tmp", dir=path.parent)
    os.close(handle)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def handed_on_matches(path) -> bool:
    """True if the artefact ``path`` hands on no spec, or the spec file beside it is
    the one it was written with (same SHA-256); False if that file is missing,
    edited, or from another run (a write killed between the two files)."""
    with h5py.File(path, "r") as f:
        name, expected = f.attrs.get("handed_on_file"), f.attrs.get("handed_on_sha256")
    if name is None:
        return True
    beside = Path(path).with_name(str(name))
    return beside.is_file() and file_sha256(beside) == str(expected)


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
        raise UserError(f"{path}: expected a '{kind}' artefact, found kind={_plain(found)!r}")
    if version != ARTEFACT_SCHEMA_VERSION:
        f.close()
        raise UserError(f"{path}: artefact schema_version {_plain(version)!r} is not supported "
                        f"(this hydrosize reads {ARTEFACT_SCHEMA_VERSION}); run its stage again")
    return f


def _plain(value):
    """An HDF5 attribute as a plain Python value, for messages (numpy 2 prints ``np.int64(1)``)."""
    return value.item() if isinstance(value, np.generic) else text(value) if isinstance(value, bytes) else value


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


def put_texts(group, name, values):
    """A dataset of strings (names, reasons; ``units`` "-"), empty or not."""
    return put_dataset(group, name, np.array([str(v) for v in values], dtype=str), "-")


def put_transfer_function(group, system, discrete=None):
    """A continuous :class:`~hydrosize.lti.Zpk` and, if given, its sampled
    :class:`~hydrosize.lti.DiscreteFilter` (subgroup ``discrete/``) into ``group``:
    the one layout of every stage's controllers and prefilters."""
    num, den = system.num_den()
    put_dataset(group, "gain", system.gain, "-", description="gain of s^integrators G(s) at s -> 0 (normalised form)")
    put_dataset(group, "zeros_rad_s", np.asarray(system.zeros_rad_s, dtype=float), "rad/s",
                description="real zeros of (s/z+1)")
    put_dataset(group, "poles_rad_s", np.asarray(system.poles_rad_s, dtype=float), "rad/s",
                description="real poles of (s/p+1)")
    for key in ("complex_zeros", "complex_poles"):
        put_dataset(group, key, np.asarray(getattr(system, key), dtype=float).reshape(-1, 2), "rad/s, -",
                    description="rows wn, zeta")
    put_dataset(group, "num", num, "-", description="numerator in s, highest power first")
    put_dataset(group, "den", den, "-", description="denominator in s, highest power first")
    group.attrs["integrators"] = system.integrators
    group.attrs["hf_gain_db"] = system.hf_gain_db
    group.attrs["relative_degree"] = system.relative_degree
    group.attrs["formula"] = system.describe()
    if discrete is not None:
        d = group.create_group("discrete")
        put_dataset(d, "num", discrete.num, "-", description="numerator in z, highest power first")
        put_dataset(d, "den", discrete.den, "-", description="denominator in z, highest power first")
        put_dataset(d, "sos", discrete.sos, "-", description="second-order sections b0 b1 b2 a0 a1 a2")
        prewarp = discrete.prewarp_frequency_rad_s
        d.attrs.update({"sample_time_s": discrete.sample_time_s, "method": discrete.method,
                        "prewarp_frequency_rad_s": np.nan if prewarp is None else prewarp,
                        "nyquist_gain_db": discrete.nyquist_gain_db})


def read_transfer_function(group):
    """The ``(Zpk, DiscreteFilter or None)`` a group written by :func:`put_transfer_function` holds."""
    from hydrosize.lti import DiscreteFilter, Zpk

    system = Zpk(float(group["gain"][()]), tuple(float(z) for z in group["zeros_rad_s"][()]),
                 tuple(float(p) for p in group["poles_rad_s"][()]),
                 tuple((float(w), float(z)) for w, z in group["complex_zeros"][()]),
                 tuple((float(w), float(z)) for w, z in group["complex_poles"][()]),
                 int(group.attrs["integrators"]))
    if "discrete" not in group:
        return system, None
    d = group["discrete"]
    prewarp = float(d.attrs["prewarp_frequency_rad_s"])
    return system, DiscreteFilter.from_sos(d["sos"][()], float(d.attrs["sample_time_s"]), text(d.attrs["method"]),
                                           None if np.isnan(prewarp) else prewarp)


def text(value) -> str:
    """An HDF5 string attribute or element as ``str``."""
    return value.decode() if isinstance(value, bytes) else str(value)


def texts(dataset) -> list:
    """An HDF5 string dataset as a list of ``str``."""
    return [text(v) for v in np.atleast_1d(dataset[()])]


def spec_from_yaml(yaml_text: str, source: str):
    """A resolved :class:`~hydrosize.specs.CaseSpec` from the YAML text an artefact stores.

    Raises
    ------
    UserError
        The text does not validate (an artefact of another hydrosize); the message names ``source``.
    """
    import warnings

    from pydantic import ValidationError

    from hydrosize.specs import CaseSpec, SpecDeprecationWarning, format_validation_error, parse_yaml_text

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SpecDeprecationWarning)  # the file's own business, not the reader's
        try:
            return CaseSpec.model_validate(parse_yaml_text(yaml_text, source))
        except ValidationError as error:
            raise UserError(format_validation_error(error, source)) from None


def read_spec(f, attribute: str = "spec_yaml"):
    """The resolved :class:`~hydrosize.specs.CaseSpec` an open artefact stores in a root attribute."""
    return spec_from_yaml(text(f.attrs[attribute]), f"{f.filename} ({attribute})")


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


def named(reference: str):
    """The object a ``"module:name"`` reference names (a result's layout or figure function)."""
    module, _, name = reference.partition(":")
    return getattr(importlib.import_module(module), name)


class StageResult(ABC):
    """The base of every stage's result.

    A subclass carries its resolved ``spec`` and declares :attr:`KIND`, its
    :attr:`LAYOUT` (the functions that write and read its artefact) and its
    :attr:`FIGURES`; it implements ``summary()`` (console lines, the headline
    first), ``metrics()`` (a sweep's columns) and ``report_lines()``
    (Markdown), and ``failures()`` where a run can fail in part.

    The layout and the figures are named, ``"module:function"``, not imported:
    the artefact module reads the result type back, so the result does not
    import it (no import cycle), and matplotlib loads only when a figure is drawn.
    """

    KIND: ClassVar[str] = ""
    #: ``("module:fill", "module:read")``: ``fill(f, result)`` writes the layout into the open
    #: file, ``read(f, spec)`` reads the result back from the open, checked file.
    LAYOUT: ClassVar[tuple] = ()
    #: Figure name -> ``"module:function"``, ``function(result) -> Figure``, in the order drawn;
    #: ``{"": ...}`` for a single figure.
    FIGURES: ClassVar[dict] = {}
    #: True for a run stopped before its end (saved so it can be resumed).
    incomplete: ClassVar[bool] = False

    @abstractmethod
    def summary(self) -> list:
        """Console lines, the headline first."""

    def _fill(self, f):
        """Write this kind's layout into the open file ``f``."""
        named(self.LAYOUT[0])(f, self)

    @classmethod
    def _from_file(cls, f, spec):
        """Read this kind's layout back from the open, checked file ``f``."""
        return named(cls.LAYOUT[1])(f, spec)

    def _figure(self, name):
        """Draw figure ``name`` (one of :meth:`figure_names`)."""
        return named(self.FIGURES[name])(self)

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
        """Write this result's artefact atomically and return its path; the
        :meth:`handed_on_spec` (if any) goes beside it first, so a stamped
        artefact never stands beside a missing or old one.

        Parameters
        ----------
        path : path-like
        extra_attrs : dict, optional
            More root attributes (the pipeline's hashes).
        """
        path = Path(path)
        attrs = dict(extra_attrs or {})
        written = self.write_handed_on(path)
        if written is not None:
            attrs.update(handed_on_file=written.name, handed_on_sha256=file_sha256(written))
        return write_artefact(path, self.KIND, self._spec_yaml(), self._fill, attrs)

    def write_handed_on(self, path):
        """Write the :meth:`handed_on_spec` beside the artefact ``path`` (atomically);
        return its path, or None when this result hands on no spec.

        The artefact records the file's SHA-256 (root attributes
        ``handed_on_file``, ``handed_on_sha256``), so the pair can be checked:
        see :func:`handed_on_matches`.
        """
        handed_on = self.handed_on_spec()
        if handed_on is None:
            return None
        name, header, spec = handed_on
        target = Path(path).with_name(name)
        with atomic_path(target) as tmp:
            tmp.write_text(f"# {header}\n" + spec.to_yaml())
        return target

    def handed_on_spec(self):
        """``(file name, header line, CaseSpec)`` of a case spec this stage hands on
        beside its artefact (``optimised.yaml``, ``calibrated.yaml``), or None."""
        return None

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
        if not names:
            raise ValueError(f"this {type(self).__name__} has nothing to draw")
        name = names[0] if name is None else name
        if name not in names:
            raise ValueError(f"figure {name!r}: one of {', '.join(map(repr, names))}")
        return self._figure(name)

    def figure_names(self) -> list:
        """The figures this result draws (``""``: the one main figure)."""
        return list(self.FIGURES) or [""]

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
