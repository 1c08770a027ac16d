"""The base of every spec section, and the small types the sections share."""
import typing
import unicodedata
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

__all__ = ["check_workers", "Section", "SpecDeprecationWarning", "unfit_for_a_path"]


def _numeric(annotation) -> bool:
    """True for a number field (float, int, optional or in a list, or a choice of
    integers such as ``configuration: Literal[1, 2]``), not a bool one."""
    if annotation in (float, int):
        return True
    if typing.get_origin(annotation) is typing.Literal:
        choices = typing.get_args(annotation)
        return all(isinstance(c, int) and not isinstance(c, bool) for c in choices)
    args = typing.get_args(annotation)
    return bool(args) and bool not in args and any(_numeric(a) for a in args)


class Section(BaseModel):
    """A spec section: unknown keys are rejected, assignments validated, no
    number may be NaN or infinite (a NaN gain would run and report NaN
    metrics), and ``true``/``false`` is no number (YAML would make it 1 or 0)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_bool_numbers(cls, data):
        if isinstance(data, dict):
            for name, value in data.items():
                field = cls.model_fields.get(name)
                if field is not None and _numeric(field.annotation) and _holds_bool(value):
                    raise ValueError(f"{name}: true/false is not a number (got {value!r})")
        return data


def _holds_bool(value) -> bool:
    """True if ``value`` is a bool or holds one at any depth of its lists and mappings
    (an interval's bound, a search parameter's box)."""
    if isinstance(value, dict):
        return any(_holds_bool(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return any(_holds_bool(v) for v in value)
    return isinstance(value, bool)


def unfit_for_a_path(text: str) -> bool:
    """True if ``text`` cannot be part of a file path: a control character (NUL ends a path
    in the operating system), a lone surrogate (no file system can encode it), or an
    invisible formatting character (a bidi override such as U+202E shows a name reversed
    in a listing: ``runs/txt.exe``).

    Parameters
    ----------
    text : str
        The text to check (a case name, an output folder).
    """
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return True
    return any(unicodedata.category(c) in ("Cc", "Cf") for c in text)


class SpecDeprecationWarning(FutureWarning):
    """An old spec key or value, still accepted for one release; the message says what to write instead."""


def check_workers(value: int) -> int:
    """A worker count: a positive number of processes, or -1 for every core.

    Parameters
    ----------
    value : int
        The count given.

    Raises
    ------
    ValueError
        0, or below -1.
    """
    if value == 0 or value < -1:
        raise ValueError("workers must be a positive number of processes, or -1 for every core")
    return value


WorkerCount = Annotated[int, Field(le=1024), AfterValidator(check_workers)]
