"""Every public module, class and function documents itself (numpydoc)."""
import importlib
import inspect
import pkgutil

import hydrosize

MODULES = [m.name for m in pkgutil.walk_packages(hydrosize.__path__, "hydrosize.")
           if m.name not in ("hydrosize.__main__",)]


def _public(module):
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isclass(obj) or inspect.isfunction(obj) or hasattr(obj, "py_func"):
            yield name, obj


def test_public_api_has_docstrings():
    missing = []
    for name in MODULES:
        module = importlib.import_module(name)
        if not module.__doc__:
            missing.append(name)
        for attr, obj in _public(module):
            doc = inspect.getdoc(getattr(obj, "py_func", obj))
            if not doc:
                missing.append(f"{name}.{attr}")
    assert not missing, missing


def test_layer_two_functions_document_parameters_and_returns():
    from hydrosize.simulation import simulate
    from hydrosize.sim.integrate import integrate
    for func in (simulate, getattr(integrate, "py_func", integrate)):
        doc = inspect.getdoc(func)
        assert "Parameters\n----------" in doc and "Returns\n-------" in doc, func.__name__
