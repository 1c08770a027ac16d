"""The HDF5 side of every artefact: provenance, the atomic write, the kind and version
check on opening, the dataset and string helpers, the resolved spec read back, and
comparing two artefacts' contents.

Every artefact has the root attributes ``kind``, ``schema_version``,
``hydrosize_version``, ``created_utc``, ``spec_yaml`` (the resolved spec)
and ``spec_sha256``; every dataset has a ``units`` attribute.
"""
from __future__ import annotations

import hashlib
import io
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np

from hydrosize import __version__
from hydrosize.artefacts.files import atomic_path, file_sha256
from hydrosize.errors import UserError

__all__ = ["ARTEFACT_SCHEMA_VERSION", "PROVENANCE_ONLY", "artefact_image", "contents", "handed_on_matches", "open_artefact",
           "provenance", "put_dataset", "put_texts", "read_spec", "same_contents", "spec_from_yaml", "text", "texts",
           "write_artefact"]

# 2: every stage's artefact reads back into its result (spectra, fit settings,
# templates' responses, the analysed family, the controller's source were added).
# 5: a calibration stores its limit-cycle windows, its intervals' method and the block-robust ratios.
ARTEFACT_SCHEMA_VERSION = 5

# Root attributes that say when and by what a file was made, not what it holds.
PROVENANCE_ONLY = ("created_utc", "hydrosize_version")


def handed_on_matches(path) -> bool:
    """True if the artefact ``path`` hands on no spec, or the spec file beside it is
    the one it was written with (same SHA-256); False if that file is missing,
    edited, or from another run (a write killed between the two files).

    Parameters
    ----------
    path : path-like
        An artefact (HDF5).
    """
    with h5py.File(path, "r") as f:
        name, expected = f.attrs.get("handed_on_file"), f.attrs.get("handed_on_sha256")
    if name is None:
        return True
    beside = Path(path).with_name(str(name))
    return beside.is_file() and file_sha256(beside) == str(expected)


def provenance(kind: str, spec_yaml: str) -> dict:
    """The root attributes every artefact carries.

    Parameters
    ----------
    kind : str
        The artefact kind (``simulation``, ``optimization``, ...).
    spec_yaml : str
        The resolved spec as YAML text (stored with its SHA-256).
    """
    return {
        "kind": kind,
        "schema_version": ARTEFACT_SCHEMA_VERSION,
        "hydrosize_version": __version__,
        "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "spec_yaml": spec_yaml,
        "spec_sha256": hashlib.sha256(spec_yaml.encode("utf-8")).hexdigest(),
    }


def artefact_image(kind: str, spec_yaml: str, fill, extra_attrs=None) -> bytes:
    """An artefact's bytes, built in memory: provenance, ``extra_attrs``, then ``fill(file)``.

    HDF5 then never writes to a disk that can fail it: on a full disk the library's error
    paths crashed the process (a segfault when the file was closed); plain writes of the
    image fail with an ``OSError`` instead.

    Parameters
    ----------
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
    bytes
    """
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        f.attrs.update(provenance(kind, spec_yaml))
        f.attrs.update(extra_attrs or {})
        fill(f)
    return buffer.getvalue()


def write_artefact(path, kind: str, spec_yaml: str, fill, extra_attrs=None) -> Path:
    """Write an HDF5 artefact atomically: its image built in memory (:func:`artefact_image`),
    then written beside ``path`` and moved onto it.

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

    Raises
    ------
    OSError
        The file cannot be written (a full disk, a read-only one); nothing is left behind.
    """
    path = Path(path)
    image = artefact_image(kind, spec_yaml, fill, extra_attrs)
    with atomic_path(path) as tmp:
        tmp.write_bytes(image)
    return path


def open_artefact(path, kind: str) -> h5py.File:
    """Open an artefact for reading, checking that it is of ``kind`` and of a
    schema version this hydrosize reads; raise :class:`UserError` otherwise.

    Parameters
    ----------
    path : path-like
    kind : str
        The kind expected (the root attribute ``kind``).
    """
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: artefact not found")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise UserError(f"{path}: not an HDF5 file") from None
    try:
        found = f.attrs.get("kind")
        version = f.attrs.get("schema_version")
    except (OSError, TypeError, ValueError):   # an attribute h5py cannot read back
        f.close()
        raise UserError(f"{path}: its root attributes cannot be read; a damaged artefact") from None
    if not isinstance(found, (str, bytes)) or text(found) != kind:
        f.close()
        raise UserError(f"{path}: expected a '{kind}' artefact, found kind={_plain(found)!r}")
    if not isinstance(version, (int, np.integer)) or version != ARTEFACT_SCHEMA_VERSION:
        f.close()
        raise UserError(f"{path}: artefact schema_version {_plain(version)!r} is not supported "
                        f"(this hydrosize reads {ARTEFACT_SCHEMA_VERSION}); run its stage again")
    foreign = _foreign_storage(f)
    if foreign:
        f.close()
        raise UserError(f"{path}: {foreign}; an artefact holds its data itself (hydrosize never writes "
                        f"links, external or virtual storage), so this one is refused")
    return f


def _foreign_storage(f) -> str:
    """What in an open file points outside its own data (empty: nothing): a link (external,
    soft), a dataset stored in another file (external raw storage) or a virtual dataset."""
    found = []

    def visit(name, link):
        if isinstance(link, h5py.ExternalLink):
            found.append(f"/{name} is an external link to {link.filename}:{link.path}")
        elif isinstance(link, h5py.SoftLink):
            found.append(f"/{name} is a soft link to {link.path}")
        else:
            item = f.get(name)
            if isinstance(item, h5py.Dataset):
                storage = item.id.get_create_plist()   # one property list, not one per question
                if storage.get_external_count():
                    where = storage.get_external(0)[0].decode("utf-8", "replace")
                    found.append(f"/{name} is stored in {where!r} (external raw storage)")
                elif storage.get_layout() == h5py.h5d.VIRTUAL:
                    found.append(f"/{name} is a virtual dataset")
        return None if len(found) < 1 else True   # the first is enough

    f.visititems_links(visit)
    return found[0] if found else ""


def _plain(value):
    """An HDF5 attribute as a plain Python value, for messages (numpy 2 prints ``np.int64(1)``)."""
    if isinstance(value, np.ndarray):
        return value.tolist() if value.size <= 8 else f"an array of shape {value.shape}"
    return value.item() if isinstance(value, np.generic) else text(value) if isinstance(value, bytes) else value


def put_dataset(group, name, data, units, compress: bool = False, **attrs):
    """Create dataset ``name`` with its ``units`` (and any other attributes);
    text arrays are stored as HDF5 strings, long series gzip-compressed.

    Parameters
    ----------
    group : h5py.Group
    name : str
    data : array_like
        Numbers, or text (stored as HDF5 strings).
    units : str
        The ``units`` attribute ("-" for none).
    compress : bool
        Gzip (with shuffle) a dataset of more than one element.
    **attrs
        More attributes of the dataset (``description=...``).
    """
    data = np.asarray(data)
    if data.dtype.kind in "UO":
        data = np.array([str(v) for v in data.ravel()], dtype=h5py.string_dtype()).reshape(data.shape)
    options = {"compression": "gzip", "shuffle": True} if compress and data.ndim and data.size > 1 else {}
    dataset = group.create_dataset(name, data=data, **options)
    dataset.attrs["units"] = units
    dataset.attrs.update(attrs)
    return dataset


def put_texts(group, name, values):
    """A dataset of strings (names, reasons; ``units`` "-"), empty or not.

    Parameters
    ----------
    group : h5py.Group
    name : str
    values : iterable
        Each is stored as its ``str``.
    """
    return put_dataset(group, name, np.array([str(v) for v in values], dtype=str), "-")


def text(value) -> str:
    """An HDF5 string attribute or element as ``str``.

    Parameters
    ----------
    value : bytes or str or object
        An attribute's or an element's value as h5py returns it.
    """
    return value.decode() if isinstance(value, bytes) else str(value)


def texts(dataset) -> list:
    """An HDF5 string dataset as a list of ``str``.

    Parameters
    ----------
    dataset : h5py.Dataset
        A string dataset (a scalar gives a list of one).
    """
    return [text(v) for v in np.atleast_1d(dataset[()])]


def spec_from_yaml(yaml_text: str, source: str):
    """A resolved :class:`~hydrosize.specs.CaseSpec` from the YAML text an artefact stores.

    Parameters
    ----------
    yaml_text : str
        The spec as the artefact stores it.
    source : str
        What to call it in a message (the file and the attribute).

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
    """The resolved :class:`~hydrosize.specs.CaseSpec` an open artefact stores in a root attribute.

    Parameters
    ----------
    f : h5py.File
        An open artefact.
    attribute : str
        The root attribute holding the spec's YAML.
    """
    return spec_from_yaml(text(f.attrs[attribute]), f"{f.filename} ({attribute})")


def contents(path, ignore_attrs=PROVENANCE_ONLY, timings: bool = True) -> dict:
    """Every attribute and dataset of an artefact, flattened to ``{"/group/name": value}``.

    Two artefacts hold the same thing when their contents are equal
    (:func:`same_contents`); attributes named in ``ignore_attrs`` are left out
    (by default when and by which version it was made), and with
    ``timings=False`` also the wall times (attributes ending ``wall_time_s``),
    which measure the machine, not the result.

    An artefact that is a zip archive (an FMU) gives each member by its name: an HDF5
    member's contents under ``member:/group/name``, any other member's bytes.

    Parameters
    ----------
    path : path-like
        An artefact (HDF5, or a zip archive holding one).
    ignore_attrs : sequence of str
        Attribute names left out (anywhere in the file).
    timings : bool
        False: leave out the attributes ending ``wall_time_s`` too.
    """
    import zipfile

    if zipfile.is_zipfile(path):
        out = {}
        with zipfile.ZipFile(path) as archive:
            for name in sorted(archive.namelist()):
                data = archive.read(name)
                if name.endswith(".h5"):
                    for key, value in contents(io.BytesIO(data), ignore_attrs, timings).items():
                        out[f"{name}:{key}"] = value
                else:
                    out[name] = np.frombuffer(data, dtype=np.uint8)
        return out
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
    """The keys at which two artefacts differ (empty: the same contents); see :func:`contents`.

    Parameters
    ----------
    path_a, path_b : path-like
        The two artefacts.
    ignore_attrs : sequence of str
        Attribute names left out (see :func:`contents`).
    timings : bool
        False: wall times are not compared.
    """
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
