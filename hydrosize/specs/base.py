"""The base of every spec section, and the small types the sections share."""
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field


class Section(BaseModel):
    """A spec section: unknown keys are rejected, assignments validated, and
    no number may be NaN or infinite (a NaN gain would run and report NaN metrics)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


class SpecDeprecationWarning(FutureWarning):
    """An old spec key or value, still accepted for one release; the message says what to write instead."""


def check_workers(value: int) -> int:
    """A worker count: a positive number of processes, or -1 for every core."""
    if value == 0 or value < -1:
        raise ValueError("workers must be a positive number of processes, or -1 for every core")
    return value


WorkerCount = Annotated[int, Field(le=1024), AfterValidator(check_workers)]
