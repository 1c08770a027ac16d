"""Every public module, class and function documents itself (numpydoc)."""
import dataclasses
import importlib
import inspect
import pkgutil
import re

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


def _section_names(doc: str, *headings) -> set:
    """The names a numpydoc section lists (``name : type`` lines; ``a, b : type`` gives both)."""
    names = set()
    for heading in headings:
        match = re.search(rf"^{heading}\n-{{3,}}\n(.*?)(?=^\S[^\n]*\n-{{3,}}\n|\Z)", doc, re.S | re.M)
        if match:
            for line in match.group(1).splitlines():
                if line and not line[0].isspace():
                    names |= {n.strip().lstrip("*") for n in line.split(" : ")[0].split(",")}
    return names


def _api():
    """The package-level API: what ``hydrosize`` and each of its packages export."""
    packages = ["hydrosize"] + [f"hydrosize.{m.name}" for m in pkgutil.iter_modules(hydrosize.__path__) if m.ispkg]
    for package in packages:
        module = importlib.import_module(package)
        for name in getattr(module, "__all__", []):
            yield f"{package}.{name}", getattr(module, name)


def _undocumented(obj) -> list:
    """Parameters (of a function, a public method, a constructor) or dataclass fields its docstring leaves out."""
    out = []
    doc = inspect.getdoc(obj) or ""
    if inspect.isclass(obj):
        if dataclasses.is_dataclass(obj):
            listed = _section_names(doc, "Attributes", "Parameters")
            out += [f.name for f in dataclasses.fields(obj) if f.init and not f.name.startswith("_")
                    and f.name not in listed]
        elif "__init__" in vars(obj):
            listed = _section_names(doc, "Parameters") | _section_names(inspect.getdoc(obj.__init__) or "",
                                                                       "Parameters")
            out += [p for p in list(inspect.signature(obj.__init__).parameters)[1:] if p not in listed]
        for name, method in vars(obj).items():
            if inspect.isfunction(method) and not name.startswith("_"):
                out += [f"{name}({p})" for p in _undocumented(method)]
        return out
    function = getattr(obj, "py_func", obj)
    parameters = [p for p in inspect.signature(function).parameters if p not in ("self", "cls")]
    listed = _section_names(doc, "Parameters")
    return [p for p in parameters if p not in listed]


def test_the_package_api_documents_every_parameter():
    # As python-control's docstrings_test: each exported function, public method and dataclass field.
    missing = {name: gaps for name, obj in _api() if (inspect.isclass(obj) or inspect.isfunction(obj)
                                                      or hasattr(obj, "py_func")) and (gaps := _undocumented(obj))}
    assert not missing, "\n".join(f"{name}: {gaps}" for name, gaps in missing.items())


def _command_undocumented(function) -> list:
    """A command's parameters without a help text in their ``typer.Option``/``typer.Argument``
    (its docstring is the command's help; the options document themselves in ``--help``)."""
    import typer.models

    return [p.name for p in inspect.signature(function).parameters.values()
            if p.annotation not in (typer.Context, "typer.Context")
            and not (isinstance(p.default, typer.models.ParameterInfo) and p.default.help)]


def _is_command(function) -> bool:
    import typer.models

    return any(isinstance(p.default, typer.models.ParameterInfo) for p in inspect.signature(function).parameters.values())


def test_every_public_function_and_method_documents_every_parameter():
    # Every module's, not only the package API's; a command's options carry their own help.
    missing = {}
    for name in MODULES:
        for attr, obj in _public(importlib.import_module(name)):
            function = getattr(obj, "py_func", obj)
            gaps = (_command_undocumented(function) if inspect.isfunction(function) and _is_command(function)
                    else _undocumented(obj))
            if gaps:
                missing[f"{name}.{attr}"] = gaps
    assert not missing, "\n".join(f"{name}: {gaps}" for name, gaps in missing.items())
