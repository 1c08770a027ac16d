"""Lazy package exports (PEP 562): a package names its public objects and the
modules they live in, and a module is imported when one of its names is first
used. ``import hydrosize.optimize`` then costs nothing; ``from hydrosize.optimize
import minimize`` imports the optimiser and not the simulator, numba or h5py.

>>> from hydrosize.optimize import minimize
>>> minimize.__module__
'hydrosize.optimize.core'
"""
from __future__ import annotations

import importlib
import sys
from collections.abc import Mapping

__all__ = ["exports"]


def exports(package: str, names: Mapping[str, str]):
    """``__getattr__``, ``__dir__`` and ``__all__`` for ``package``, whose public ``names`` live in
    the modules given relative to it (``{"minimize": ".core"}``).

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    names : mapping
        Public name -> the module that defines it, relative to ``package`` (``.core``).

    Returns
    -------
    tuple
        ``(__getattr__, __dir__, __all__)``, to assign at the package's top level.
    """
    names = dict(names)

    def __getattr__(name):
        if name not in names:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(names[name], package), name)
        setattr(sys.modules[package], name, value)  # later lookups skip this function
        return value

    def __dir__():
        return sorted(set(vars(sys.modules[package])) | set(names))

    return __getattr__, __dir__, sorted(names)
