"""The one layout of every stage's controllers and prefilters: a continuous
:class:`~hydrosize.lti.Zpk` and its sampled :class:`~hydrosize.lti.DiscreteFilter`."""
from __future__ import annotations

import numpy as np

from hydrosize.artefacts.hdf5 import put_dataset, text
from hydrosize.errors import UserError

__all__ = ["put_transfer_function", "read_transfer_function"]


def put_transfer_function(group, system, discrete=None):
    """A continuous :class:`~hydrosize.lti.Zpk` and, if given, its sampled
    :class:`~hydrosize.lti.DiscreteFilter` (subgroup ``discrete/``) into ``group``:
    the one layout of every stage's controllers and prefilters.

    Parameters
    ----------
    group : h5py.Group
        Where the layout goes.
    system : Zpk
        The continuous transfer function.
    discrete : DiscreteFilter, optional
        Its sampled implementation.
    """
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
    """The ``(Zpk, DiscreteFilter or None)`` a group written by :func:`put_transfer_function` holds.

    Parameters
    ----------
    group : h5py.Group
        A group written by :func:`put_transfer_function`.
    """
    from hydrosize.lti import DiscreteFilter, Zpk

    # A controller is run: a NaN or inf in any coefficient would run as a NaN command.
    for name in ("gain", "zeros_rad_s", "poles_rad_s", "complex_zeros", "complex_poles", "num", "den", "discrete/sos",
                 "discrete/num", "discrete/den"):
        if name in group and not np.all(np.isfinite(np.asarray(group[name][()], dtype=float))):
            raise UserError(f"{group.file.filename}: {group.name}/{name} holds a NaN or an infinity; a damaged "
                            f"artefact (write it again with its stage)")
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
