"""The package keeps its shape: the layer order of docs/architecture.md holds
for every import (no module imports a higher layer, no import cycle, lazy ones included),
every registered stage has its command, its README row and its user guide,
and the README's layout names every package."""
import ast
import re
from pathlib import Path

import pytest

from hydrosize.stages import STAGES

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "hydrosize"
ARCHITECTURE = ROOT / "docs" / "architecture.md"
README = ROOT / "README.md"


def _layers() -> dict:
    """``{module or package: layer}`` from the table of docs/architecture.md."""
    layers = {}
    for line in ARCHITECTURE.read_text().splitlines():
        match = re.match(r"\|\s*(\d+)\s*\|(.*?)\|", line)
        if match:
            for name in re.findall(r"`(hydrosize[\w.]*)`", match.group(2)):
                layers[name] = int(match.group(1))
    return layers


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, top_level_only: bool) -> set:
    """The hydrosize modules a file imports (anywhere, or at module level only)."""
    return _imports_of(path.read_text(), _module_name(path), path.name == "__init__.py", top_level_only)


def _exports(path: Path) -> dict:
    """A lazy package's ``{name: module}`` (``hydrosize.lazy.exports``), from its ``__init__.py``."""
    for node in ast.parse(path.read_text()).body:
        if (isinstance(node, ast.Assign) and isinstance(node.value, ast.Call)
                and getattr(node.value.func, "id", "") in ("exports", "_exports")):
            names = node.value.args[1]
            return {key.value: value.value for key, value in zip(names.keys, names.values)}
    return {}


EXPORTS = {_module_name(p): _exports(p) for p in PACKAGE.rglob("__init__.py")}


def _imports_of(source: str, module: str, is_package: bool, top_level_only: bool) -> set:
    tree = ast.parse(source)
    nodes = tree.body if top_level_only else ast.walk(tree)
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("hydrosize")}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative import
                base = ".".join(module.split(".")[:len(module.split(".")) - node.level + is_package]
                                + ([node.module] if node.module else []))
            if base.startswith("hydrosize"):
                found.add(base)
                # `from hydrosize.x import y` may import the submodule hydrosize.x.y, or the
                # module a lazy package takes y from
                for alias in node.names:
                    if (PACKAGE.parent / (base.replace(".", "/") + f"/{alias.name}.py")).is_file():
                        found.add(f"{base}.{alias.name}")
                    elif alias.name in EXPORTS.get(base, {}):
                        found.add(base + EXPORTS[base][alias.name])
    return found


def _layer_of(module: str, layers: dict):
    candidates = [name for name in layers if module == name or module.startswith(name + ".")]
    return layers[max(candidates, key=len)] if candidates else None


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_has_a_layer():
    layers = _layers()
    assert layers, "docs/architecture.md has no layer table"
    missing = [_module_name(p) for p in MODULES if _layer_of(_module_name(p), layers) is None]
    assert not missing, f"modules in no layer of docs/architecture.md: {missing}"


def test_no_module_imports_a_higher_layer():
    layers = _layers()
    upward = []
    for path in MODULES:
        module = _module_name(path)
        own = _layer_of(module, layers)
        for target in _imports(path, top_level_only=False):
            theirs = _layer_of(target, layers)
            if theirs is not None and theirs > own:
                upward.append(f"{module} (layer {own}) imports {target} (layer {theirs})")
    assert not upward, "\n".join(upward)


def test_no_import_cycle_lazy_ones_included():
    graph = {_module_name(p): _imports(p, top_level_only=False) - {_module_name(p)} for p in MODULES}
    state = {}

    def visit(node, stack):
        state[node] = "open"
        for target in sorted(graph.get(node, ())):
            if target not in graph:
                continue
            if state.get(target) == "open":
                cycle = stack[stack.index(target):] + [target]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if target not in state:
                visit(target, stack + [target])
        state[node] = "done"

    for node in graph:
        if node not in state:
            visit(node, [node])


def test_the_checker_counts_lazy_relative_and_lazily_exported_imports():
    source = ("import hydrosize.lti\nfrom . import zpk\ndef f():\n    from hydrosize.cli import app\n"
              "    from hydrosize.optimize import minimize\n")
    everywhere = _imports_of(source, "hydrosize.lti.probe", False, top_level_only=False)
    assert {"hydrosize.lti", "hydrosize.lti.zpk", "hydrosize.cli", "hydrosize.optimize.core"} <= everywhere
    assert "hydrosize.cli" not in _imports_of(source, "hydrosize.lti.probe", False, top_level_only=True)
    assert _layer_of("hydrosize.cli", _layers()) > _layer_of("hydrosize.lti.zpk", _layers())


def stage_problems(stages, commands, readme: str) -> list:
    """What a registry's stages lack: a command (with the entry's help), a README row, a user
    guide, the README's link to it (the toy-stage test runs it on a registry with one more)."""
    problems = []
    for stage in stages:
        if stage.name not in commands:
            problems.append(f"no command for stage {stage.name}")
        elif not commands[stage.name].help.startswith(stage.help.split(";")[0]):
            problems.append(f"the {stage.name} command's help is not its entry's")
        if not re.search(rf"^\| `hydrosize {stage.name} SPEC", readme, re.M):
            problems.append(f"README has no row for {stage.name}")
        if not (ROOT / stage.docs).is_file():
            problems.append(f"no user guide {stage.docs}")
        if f"({stage.docs})" not in readme:
            problems.append(f"README does not link {stage.docs}")
    return problems


def test_every_stage_has_a_command_a_readme_row_and_a_user_guide():
    from typer.main import get_command

    from hydrosize.cli import app

    assert stage_problems(STAGES, get_command(app).commands, README.read_text()) == []


def test_every_stage_runner_and_result_is_exported_at_the_top_under_a_name_no_module_has():
    import hydrosize

    modules = {path.stem for path in PACKAGE.rglob("*.py")} | {path.name for path in PACKAGE.rglob("*")
                                                               if path.is_dir() and (path / "__init__.py").is_file()}
    for stage in STAGES:
        runner = stage.runner.split(":")[1]
        assert runner not in modules, f"stage {stage.name}'s runner {runner} has a module's name"
        assert getattr(hydrosize, runner) is stage.run_function(), stage.name
        result = stage.result.split(":")[1]
        assert getattr(hydrosize, result) is stage.result_type(), stage.name
        assert {runner, result} <= set(hydrosize.__all__), stage.name
    with pytest.raises(AttributeError, match="no attribute 'size_valve'"):
        hydrosize.size_valve


def test_the_readme_command_table_lists_exactly_the_commands():
    from typer.main import get_command

    from hydrosize.cli import app

    rows = set(re.findall(r"^\| `hydrosize ([\w-]+)", README.read_text(), re.M))
    assert rows == set(get_command(app).commands)


def test_the_readme_layout_names_every_package_and_top_level_module():
    layout = README.read_text().split("## Layout", 1)[1]
    names = {p.name for p in PACKAGE.iterdir() if (p.is_dir() and (p / "__init__.py").is_file())
             or (p.suffix == ".py" and p.name not in ("__init__.py", "__main__.py"))}
    missing = sorted(n for n in names if f"hydrosize/{n}" not in layout)
    assert not missing, f"README's Layout omits {missing}"


def test_every_docs_page_is_linked_from_the_readme():
    readme = README.read_text()
    missing = [p.name for p in (ROOT / "docs").glob("*.md") if f"(docs/{p.name})" not in readme]
    assert not missing, f"README's documentation list omits {missing}"


def test_every_result_declares_a_layout_and_figures_that_exist():
    from hydrosize.artefacts import StageResult, named

    for stage in STAGES:
        result = named(stage.result)
        assert issubclass(result, StageResult) and result.KIND == stage.kind, stage.name
        overrides = {name for name in ("_fill", "_from_file", "_figure") if name in vars(result)}
        if {"_fill", "_from_file"} - overrides:
            assert len(result.LAYOUT) == 2 and all(callable(named(r)) for r in result.LAYOUT), stage.name
        if "_figure" not in overrides:
            assert result.FIGURES and all(callable(named(r)) for r in result.FIGURES.values()), stage.name


def _public_definitions(tree) -> set:
    return {node.name for node in tree.body if isinstance(node, (ast.FunctionDef, ast.ClassDef))
            and not node.name.startswith("_")}


def test_every_module_says_what_it_exports_and_exports_what_it_defines():
    import importlib

    for path in MODULES:
        name = _module_name(path)
        module = importlib.import_module(name)
        exported = getattr(module, "__all__", None)
        assert exported is not None, f"{name} has no __all__"
        missing = [n for n in exported if not hasattr(module, n)]
        assert not missing, f"{name}.__all__ names what it does not have: {missing}"
        unlisted = sorted(_public_definitions(ast.parse(path.read_text())) - set(exported))
        assert not unlisted, f"{name} defines public {unlisted} outside its __all__"
