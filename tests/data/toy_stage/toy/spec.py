"""The ``toy`` section."""
from pydantic import Field

from hydrosize.specs.base import Section


class ToySpec(Section):
    """The toy stage's settings."""

    gain: float = Field(1.0, gt=0, description="Scales the peak velocity, 1.")
