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


def exports(package: str, names: Mapping[str, str], more=None):
    """``__getattr__``, ``__dir__`` and ``__all__`` for ``package``, whose public ``names`` live in
    the modules given relative to it (``{"minimize": ".core"}``).

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    names : mapping
        Public name -> the module that defines it, relative to ``package`` (``.core``).
    more : str, optional
        ``module:function`` of a ``function() -> {name: absolute module}``: public names known
        only when first asked for (the top-level package's stage runners, from the registry,
        which is not collected at import). It is a name, not an import, as the registry names
        runners: loaded on use. ``__all__`` is then computed on first use too, and the third
        value returned is None.

    Returns
    -------
    tuple
        ``(__getattr__, __dir__, __all__)``, to assign at the package's top level.
    """
    names = dict(names)
    late = {}

    def every() -> dict:
        if more is not None and not late:
            module, function = more.split(":")
            late.update(getattr(importlib.import_module(module), function)())
        return {**names, **late}

    def __getattr__(name):
        if name == "__all__" and more is not None:
            value = sorted(every())
        else:
            known = names if name in names else every()
            if name not in known:
                raise AttributeError(f"module {package!r} has no attribute {name!r}")
            value = getattr(importlib.import_module(known[name], package), name)
        setattr(sys.modules[package], name, value)  # later lookups skip this function
        return value

    def __dir__():
        return sorted(set(vars(sys.modules[package])) | set(every()))

    return __getattr__, __dir__, (None if more is not None else sorted(names))
