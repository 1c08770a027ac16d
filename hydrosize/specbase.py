"""The base of every spec section (``hydrosize.specs`` and ``hydrosize.qft.spec``)."""
from pydantic import BaseModel, ConfigDict


class Section(BaseModel):
    """A spec section: unknown keys are rejected and assignments validated."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)
