"""The ``solver``, ``metrics`` and ``output`` sections."""
from __future__ import annotations

from typing import Literal, Optional

from pydantic import Field, field_validator

from hydrosize.specs.base import Section, unfit_for_a_path

__all__ = ["DEFAULT_METHOD", "DEFAULT_RTOL", "DEFAULT_STEP_S", "SUBSTEPPING_METHODS", "MetricsSpec",
           "OutputSpec", "SolverSpec"]

# Defaults per configuration, measured on the shipped cases (docs/benchmarks.md):
# steps are the largest that pass the convergence test of tests/test_integrator.py.
# Configuration 1 (stiff only along the real axis: a chamber relaxing through an
# open POCV) runs RKC, 3.7-5.1x faster than RK4 at RK4's accuracy; configuration 2
# (stiff line nodes behind the CBVs, violent CBV chatter) runs TR-BDF2, twice as
# fast as RKC there and 13-20x faster than RK4. The substepping methods take a
# whole number of steps per output sample, none longer than their default.
DEFAULT_METHOD = {1: "rkc", 2: "trbdf2"}
DEFAULT_STEP_S = {"rk4": {1: 1e-4, 2: 2e-5}, "trbdf2": {1: 2.5e-4, 2: 1e-3}, "rkc": {1: 1e-3, 2: 1e-3}}
DEFAULT_RTOL = {"trbdf2": {1: 1e-6, 2: 1e-5}, "rkc": {1: 1e-6, 2: 1e-5}, "rk4": {1: None, 2: None}}
SUBSTEPPING_METHODS = ("trbdf2", "rkc")


class SolverSpec(Section):
    """Fixed-step integration: RKC or TR-BDF2 (with local substepping), or RK4."""

    method: Optional[Literal["rkc", "trbdf2", "rk4"]] = Field(
        None,
        description="rkc: explicit second-order Runge-Kutta-Chebyshev, its stage count set by the stiffness, "
                    "halving its step locally where its error estimate asks; trbdf2: L-stable implicit "
                    "TR-BDF2 with Newton iterations and the same local halving; rk4: classical explicit "
                    "Runge-Kutta. Default rkc for configuration 1, trbdf2 for configuration 2 and for "
                    "configuration 1 with a dynamic valve (docs/model.md, Integration).")
    step_s: Optional[float] = Field(
        None, gt=0, le=0.01,
        description="Integration step, s. Default for rkc 1e-3; for trbdf2 2.5e-4 (configuration 1) or 1e-3 "
                    "(configuration 2); rkc and trbdf2 shorten it to a whole number of steps per output "
                    "sample. For rk4 1e-4 (configuration 1) or 2e-5 (configuration 2).")
    rtol: Optional[float] = Field(
        None, gt=0, le=1e-2,
        description="rkc and trbdf2: relative tolerance on the local error estimate that decides where a step "
                    "is split (each state's scale is its magnitude plus a typical value), -. Default 1e-6 "
                    "(configuration 1), 1e-5 (configuration 2).")
    # At least one sample per 100 s: a rate near zero made the steps per sample overflow.
    output_rate_hz: float = Field(1000.0, ge=0.01, le=1e6, description="Rate of the saved series and of the jerk, Hz.")


class MetricsSpec(Section):
    """How jerk and quadrants are computed from the run."""

    jerk_filter: Literal["butterworth", "none"] = Field(
        "butterworth", description="Zero-phase low-pass on acceleration before differentiating.")
    jerk_cutoff_hz: float = Field(50.0, gt=0, description="Low-pass cut-off, Hz (below half the output rate).")
    jerk_filter_order: int = Field(2, ge=1, le=8, description="Butterworth order.")
    rest_velocity_m_s: float = Field(2e-3, ge=0, le=1, description="Below this speed the quadrant is 0 (at rest), m/s.")


class OutputSpec(Section):
    """Where artefacts go."""

    directory: Optional[str] = Field(
        None, description="Folder for the artefacts; default runs/<spec file stem>, relative to the working folder.")

    @field_validator("directory")
    @classmethod
    def _a_path(cls, directory):
        # A NUL cannot reach the file system; other control characters are a pasting slip.
        if directory is not None and unfit_for_a_path(directory):
            raise ValueError("a folder path holds no control characters (such as NUL) and no invisible formatting "
                             "characters (such as the bidi override U+202E)")
        return directory


