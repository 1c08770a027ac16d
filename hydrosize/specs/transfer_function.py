"""One transfer-function syntax for every section (controllers, prefilters,
tracking bounds, weights).

Either factored, in one of the thesis's two forms::

    {gain: 530467, zeros_rad_s: [19, 2.967], poles_rad_s: [414, 0.0828]}          # time_constant (eq. 6.18)
    {form: roots, gain: 0.032019, zeros_rad_s: [128, 51.87], poles_rad_s: [5.324, 39.93]}   # eq. 6.19
    {gain: 1, complex_poles: [{wn_rad_s: 5.48, zeta: 1.0}], integrators: 1}

or as polynomials in s, highest power first::

    {num: [1], den: [0.0333, 0.365, 1]}

Accepted for one release with a deprecation message: ``form: normalised``
(now ``time_constant``), ``form: zpk`` (now ``roots``) and complex pairs as
``[wn, zeta]`` lists.
"""
from __future__ import annotations

import warnings
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import AfterValidator, Field, model_validator

from hydrosize.lti import Zpk
from hydrosize.specs.base import Section, SpecDeprecationWarning

__all__ = ["ComplexPairSpec", "TransferFunctionSpec"]

_OLD_FORMS = {"normalised": "time_constant", "zpk": "roots"}


class ComplexPairSpec(Section):
    """A second-order factor: ``s^2/wn^2 + 2 zeta s/wn + 1`` (or ``s^2 + 2 zeta wn s + wn^2`` in the roots form)."""

    wn_rad_s: float = Field(gt=0, le=1e9, description="Natural frequency, rad/s.")
    zeta: float = Field(gt=-2, le=10, description="Damping ratio, - (negative: right half-plane).")


class TransferFunctionSpec(Section):
    """A transfer function: gain, zeros and poles in rad/s, or ``num``/``den`` in s."""

    form: Literal["time_constant", "roots"] = Field(
        "time_constant",
        description="time_constant: gain*prod(s/z+1)/prod(s/p+1) (eq. 6.18, the thesis's controllers); "
                    "roots: gain*prod(s+z)/prod(s+p) (eq. 6.19, its prefilters).")
    gain: Optional[float] = Field(None, description="Gain of the chosen form (a controller's in V per m/s).")
    zeros_rad_s: list[float] = Field(default_factory=list, description="Real zeros at s = -z, rad/s (negative: right half-plane).")
    poles_rad_s: list[float] = Field(default_factory=list, description="Real poles at s = -p, rad/s (negative: right half-plane).")
    complex_zeros: list[ComplexPairSpec] = Field(default_factory=list, description="Complex zero pairs by wn_rad_s, zeta.")
    complex_poles: list[ComplexPairSpec] = Field(default_factory=list, description="Complex pole pairs by wn_rad_s, zeta.")
    integrators: int = Field(0, ge=0, le=3, description="Poles at the origin.")
    num: Optional[list[float]] = Field(None, description="Or: numerator coefficients in s, highest power first.")
    den: Optional[list[float]] = Field(None, description="Or: denominator coefficients in s, highest power first.")

    @model_validator(mode="before")
    @classmethod
    def _old_syntax(cls, data):
        if not isinstance(data, dict):
            return data
        data = dict(data)
        old = data.get("form")
        if isinstance(old, str) and old in _OLD_FORMS:  # a list or a mapping is left to the field's check
            warnings.warn(SpecDeprecationWarning(
                f"form: {old} is deprecated; write form: {_OLD_FORMS[old]} (the same transfer function)"),
                stacklevel=2)
            data["form"] = _OLD_FORMS[old]
        for key in ("complex_zeros", "complex_poles"):
            pairs = data.get(key)
            if isinstance(pairs, (list, tuple)) and any(isinstance(p, (list, tuple)) for p in pairs):
                warnings.warn(SpecDeprecationWarning(
                    f"{key} as [wn, zeta] lists is deprecated; write {{wn_rad_s: ..., zeta: ...}}"), stacklevel=2)
                data[key] = [{"wn_rad_s": p[0], "zeta": p[1]} if isinstance(p, (list, tuple)) and len(p) == 2 else p
                             for p in pairs]
        return data

    @model_validator(mode="after")
    def _one_form(self):
        polynomial = self.num is not None or self.den is not None
        factored = (self.gain is not None or self.zeros_rad_s or self.poles_rad_s or self.complex_zeros
                    or self.complex_poles or self.integrators)
        if polynomial == bool(factored):
            raise ValueError("give either num and den, or gain with zeros_rad_s/poles_rad_s")
        if polynomial:
            if self.num is None or self.den is None or not any(self.den) or not any(self.num):
                raise ValueError("num and den are both needed, neither all zero")
        else:
            if self.gain is None:
                raise ValueError("gain is needed with zeros_rad_s/poles_rad_s")
            if self.gain == 0:
                raise ValueError("gain must not be zero")
            if any(v == 0 for v in self.zeros_rad_s + self.poles_rad_s):
                raise ValueError("zeros_rad_s and poles_rad_s must be non-zero (a pole at the origin: integrators)")
        return self

    def to_zpk(self) -> Zpk:
        """The transfer function as the package's :class:`~hydrosize.lti.Zpk`."""
        if self.num is not None:
            return Zpk.from_polynomials(self.num, self.den)
        return Zpk.from_form(self.gain, self.zeros_rad_s, self.poles_rad_s,
                             [(c.wn_rad_s, c.zeta) for c in self.complex_zeros],
                             [(c.wn_rad_s, c.zeta) for c in self.complex_poles], self.integrators, self.form)

    def polynomials(self) -> tuple[tuple, tuple]:
        """``(num, den)`` coefficient tuples in s, highest power first."""
        if self.num is not None:
            return tuple(self.num), tuple(self.den)
        num, den = self.to_zpk().num_den()
        return tuple(num), tuple(den)

    def magnitude(self, frequency_rad_s) -> np.ndarray:
        """|G(jw)| on the given frequencies.

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies, rad/s.
        """
        num, den = self.polynomials()
        s = 1j * np.asarray(frequency_rad_s, dtype=float)
        return np.abs(np.polyval(num, s) / np.polyval(den, s))

    @property
    def relative_degree(self) -> int:
        """Poles minus zeros."""
        num, den = self.polynomials()
        return len(np.trim_zeros(np.asarray(den, float), "f")) - len(np.trim_zeros(np.asarray(num, float), "f"))


def _check_proper(spec: TransferFunctionSpec) -> TransferFunctionSpec:
    """A filter that can run: proper, and factorable into the normalised form (no zero at s = 0)."""
    if spec.relative_degree < 0:
        raise ValueError(f"improper: {-spec.relative_degree} more zeros than poles; a realisable filter "
                         f"has no more zeros than poles")
    # A ValueError names what the form cannot hold. Coefficients near the float range's end
    # overflow in the factoring: said here once, not as numpy's warnings and its "Array must
    # not contain infs or NaNs".
    with np.errstate(all="ignore"):
        try:
            zpk = spec.to_zpk()
        except np.linalg.LinAlgError:
            zpk = None
    values = [] if zpk is None else [zpk.gain, *zpk.zeros_rad_s, *zpk.poles_rad_s,
                                     *(v for pair in zpk.complex_zeros + zpk.complex_poles for v in pair)]
    if zpk is None or not np.all(np.isfinite(values)):
        raise ValueError("its poles and zeros overflow (coefficients too large or too small to factor); "
                         "scale num and den, or give gain, zeros_rad_s and poles_rad_s")
    return spec


ProperTransferFunctionSpec = Annotated[TransferFunctionSpec, AfterValidator(_check_proper)]
"""A transfer function that can run as a filter (controllers, prefilters, tracking bounds): no more
zeros than poles, none at the origin. A weight may have either (a plain :class:`TransferFunctionSpec`)."""
