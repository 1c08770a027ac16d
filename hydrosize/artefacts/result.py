"""The base of every stage's result (:class:`StageResult`): it writes, reads back and
draws itself from what the subclass declares."""
from __future__ import annotations

import hashlib
import importlib
from abc import ABC, abstractmethod
from pathlib import Path
from typing import ClassVar

from hydrosize.artefacts import hdf5
from hydrosize.artefacts.files import atomic_path, save_figure
from hydrosize.artefacts.hdf5 import open_artefact, read_spec
from hydrosize.errors import UserError

__all__ = ["StageResult", "named"]


def _not_finite(f, patterns) -> str:
    """The first dataset matching ``patterns`` that holds a non-finite number ("" if none)."""
    if not patterns:
        return ""
    import fnmatch

    import h5py
    import numpy as np

    found = []

    def visit(name, item):
        if (isinstance(item, h5py.Dataset) and item.dtype.kind in "fc"
                and any(fnmatch.fnmatchcase(name, pattern) for pattern in patterns)
                and not np.all(np.isfinite(item[()]))):
            found.append("/" + name)
            return True
        return None

    f.visititems(visit)
    return found[0] if found else ""


def _rewritten_differs(f, result) -> str:
    """The first dataset or attribute (below the root) where the open artefact ``f`` and
    ``result`` written again differ ("" if nowhere): a reshaped, retyped, added or edited
    item that the reader took without noticing. Root attributes (provenance, the
    pipeline's hashes) and wall times are not compared."""
    import io

    import h5py

    image = h5py.File(io.BytesIO(hdf5.artefact_image(result.KIND, result._spec_yaml(), result._fill)), "r")
    with image:
        have, want = _items(f), _items(image)
        for key in sorted(set(have) | set(want)):
            if key not in have or key not in want or not _same_value(have[key], want[key]):
                return key
    return ""


def _items(f) -> dict:
    """Every dataset and every attribute below the root, ``{"/path": value, "/path@name": value}``."""
    import h5py

    out = {}

    def visit(name, item):
        for key, value in item.attrs.items():
            if not key.endswith("wall_time_s"):
                out[f"/{name}@{key}"] = value
        if isinstance(item, h5py.Dataset):
            out["/" + name] = item[()]

    f.visititems(visit)
    return out


def _same_value(a, b) -> bool:
    import numpy as np

    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return False
    texts = {"O", "S", "U"}
    if a.dtype.kind in texts or b.dtype.kind in texts:
        decode = np.vectorize(lambda v: v.decode("utf-8") if isinstance(v, bytes) else str(v), otypes=[object])
        return a.dtype.kind in texts and b.dtype.kind in texts and (a.size == 0 or bool(np.all(decode(a) == decode(b))))
    if a.dtype.kind != b.dtype.kind:
        return False
    return bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))


def _what(error: Exception) -> str:
    """A reader's error as a short phrase (h5py's KeyError names the object that is missing)."""
    message = " ".join(str(error).split())[:200]
    return f"{type(error).__name__}: {message}" if message else type(error).__name__


def named(reference: str):
    """The object a ``"module:name"`` reference names (a result's layout or figure function).

    Parameters
    ----------
    reference : str
        ``"module:name"``.
    """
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
    #: Datasets (``fnmatch`` patterns of their paths) whose every value must be finite: the
    #: reader refuses an artefact with a NaN or an infinity there (a damaged one), rather than
    #: carry it into a report or the next stage.
    FINITE: ClassVar[tuple] = ()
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

    @classmethod
    def _read_spec(cls, f):
        """The resolved spec the open artefact ``f`` was made from (its ``spec_yaml``)."""
        return read_spec(f)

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
        """Write this result's artefact atomically and return its path, with the
        :meth:`handed_on_spec` (if any) beside it: the two are moved into place together
        or not at all (the artefact first, then the spec; a failed write of either leaves
        both as they were).

        Parameters
        ----------
        path : path-like
        extra_attrs : dict, optional
            More root attributes (the pipeline's hashes).

        Raises
        ------
        OSError
            A file cannot be written (a full or read-only disk); neither is replaced.
        """
        path = Path(path)
        attrs = dict(extra_attrs or {})
        handed_on = self._handed_on_text(path)
        if handed_on is None:
            return hdf5.write_artefact(path, self.KIND, self._spec_yaml(), self._fill, attrs)
        target, text = handed_on
        attrs.update(handed_on_file=target.name, handed_on_sha256=hashlib.sha256(text.encode("utf-8")).hexdigest())
        with atomic_path(target) as spec_tmp:      # moved into place after the artefact, if it was
            spec_tmp.write_text(text, encoding="utf-8")
            hdf5.write_artefact(path, self.KIND, self._spec_yaml(), self._fill, attrs)
        return path

    def write_handed_on(self, path):
        """Write the :meth:`handed_on_spec` beside the artefact ``path`` (atomically);
        return its path, or None when this result hands on no spec.

        The artefact records the file's SHA-256 (root attributes
        ``handed_on_file``, ``handed_on_sha256``), so the pair can be checked:
        see :func:`handed_on_matches`.

        Parameters
        ----------
        path : path-like
            The artefact's path; the spec goes beside it under its own name.
        """
        handed_on = self._handed_on_text(path)
        if handed_on is None:
            return None
        target, text = handed_on
        with atomic_path(target) as tmp:
            tmp.write_text(text, encoding="utf-8")
        return target

    def _handed_on_text(self, path):
        """``(path beside the artefact, text)`` of the handed-on spec, or None."""
        handed_on = self.handed_on_spec()
        if handed_on is None:
            return None
        name, header, spec = handed_on
        return Path(path).with_name(name), f"# {header}\n" + spec.to_yaml()

    def handed_on_spec(self):
        """``(file name, header line, CaseSpec)`` of a case spec this stage hands on
        beside its artefact (``optimised.yaml``, ``calibrated.yaml``), or None."""
        return None

    @classmethod
    def read(cls, path):
        """Read an artefact of this kind back into this type.

        Parameters
        ----------
        path : path-like
            The artefact.

        Raises
        ------
        UserError
            Missing file, not HDF5, another kind or an unsupported version, storage
            outside the file (links, external or virtual datasets), or a layout the
            reader cannot take (a dataset or attribute missing, reshaped or retyped).
        """
        with open_artefact(path, cls.KIND) as f:
            not_finite = _not_finite(f, cls.FINITE)
            if not_finite:
                raise UserError(f"{path}: {not_finite} holds a NaN or an infinity where every value is finite; a "
                                f"damaged {cls.KIND} artefact (write it again with its stage)")
            try:
                result = cls._from_file(f, cls._read_spec(f))
                differs = _rewritten_differs(f, result)
            except UserError:
                raise
            except (KeyError, ValueError, TypeError, IndexError, AttributeError, OSError) as error:
                # A dataset or attribute missing, reshaped or retyped: the layout's reader met it.
                raise UserError(f"{path}: a damaged {cls.KIND} artefact ({_what(error)}); write it again with "
                                f"its stage") from None
        if differs:
            # The kind's schema is its own writer: what was read must write back to the same file.
            raise UserError(f"{path}: {differs} is not what a {cls.KIND} artefact holds there (a damaged "
                            f"artefact, or one another hydrosize version wrote); write it again with its stage")
        return result

    def plot(self, name=None):
        """One of :meth:`figure_names` (default the first) as a matplotlib ``Figure``.

        Parameters
        ----------
        name : str, optional
            The figure's name (default the first of :meth:`figure_names`).
        """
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
        """Every figure as ``<artefact stem>[_<name>].png`` beside the artefact; their paths.

        Parameters
        ----------
        artefact_path : path-like
            The artefact the figures go beside.
        """
        artefact_path = Path(artefact_path)
        written = []
        for name in self.figure_names():
            stem = artefact_path.stem + (f"_{name}" if name else "")
            written.append(save_figure(self.plot(name), artefact_path.with_name(stem + ".png")))
        return written

    def _spec_yaml(self) -> str:
        return self.spec.to_yaml()
