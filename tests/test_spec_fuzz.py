"""A property-based fuzz of the case spec (issue 17), with hypothesis.

Valid shipped specs, as written and resolved (every default filled in, so
every field is there to hit), are mutated one to three times: a leaf or a
whole section replaced by NaN, ±inf, a huge or negative number, zero, the
wrong type, a string, a bool, null or nested junk; a key deleted; an unknown
key added. Each mutant, written as YAML and read by ``load_case``, either

- validates, with no warning but a deprecation note, and then holds no NaN
  or infinity anywhere and no ``true`` read as a number where a number was
  replaced by one; or
- raises the project's :class:`~hydrosize.errors.UserError`, whose message
  starts with the file, names the field (the mutated key, or one of its
  sections), gives each problem a line starting with its field (one line
  for a single value put in or key taken out) and shows no pydantic
  internals,

and never raises anything else. A handful of invalid ones go through
``hydrosize validate`` in a subprocess too: exit 2, one line on stderr, no
traceback. ``benchmarks/fuzz_specs.py`` runs many more.
"""
import math
import re
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hydrosize.errors import UserError
from hydrosize.specs import SpecDeprecationWarning, load_case

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "configs").glob("*.yaml"))
# What a message must not show: pydantic's error types, class names, its links (as tests/test_hostile_input.py).
INTERNALS = re.compile(r"[a-z]+_(parsing|type|error|forbidden)\b|\b[A-Z][a-z]+(?:[A-Z][a-z]+)+\b|pydantic|"
                       r"tuple\[|function-after|errors\.pydantic")
# Examples per CI run: at least 1 000, in about 20 s here.
CI_EXAMPLES = 1000


def _base_specs():
    """``(label, data)``: each shipped spec as written and as resolved."""
    specs = []
    for path in SHIPPED:
        specs.append((f"{path.stem} (written)", yaml.safe_load(path.read_text())))
        specs.append((f"{path.stem} (resolved)", load_case(path).spec.model_dump(mode="json")))
    return specs


BASE_SPECS = _base_specs()

# ------------------------------------------------------------------ mutations

def _plain(text) -> bool:
    # Junk that looks like pydantic's internals (a key named dict_type) would pass for a leak when echoed.
    return not INTERNALS.search(text) and not INTERNALS.search(repr(text))


_KEYS = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_0123456789", min_size=1, max_size=12).filter(_plain)
_SCALARS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e300, 0.0, -0.0, -1.0, 5e-324]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10 ** 30, max_value=10 ** 30),
    st.booleans(),
    st.none(),
    st.text(max_size=20).filter(_plain),
    st.sampled_from(["", "nan", "inf", "1e999", "-", "true", "~", "0x10", "1_000", "[1, 2]"]),
)
JUNK = st.recursive(_SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                      st.dictionaries(_KEYS, inner, max_size=3)), max_leaves=8)


def _paths(node, prefix=()):
    """Every path into a nested spec: mapping keys and list indices."""
    found = [prefix] if prefix else []
    if isinstance(node, dict):
        for key, value in node.items():
            found += _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            found += _paths(value, prefix + (index,))
    return found


def _parent(data, path):
    for part in path[:-1]:
        data = data[part]
    return data


def _copy(node):
    if isinstance(node, dict):
        return {k: _copy(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_copy(v) for v in node]
    return node


@st.composite
def mutants(draw):
    """``(label, data, mutations)``: a shipped spec and what was done to it."""
    label, base = draw(st.sampled_from(BASE_SPECS))
    data = _copy(base)
    done = []
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        paths = _paths(data)
        operation = draw(st.sampled_from(["replace", "replace", "replace", "scale", "delete", "add"]))
        if operation == "add" or not paths:
            containers = [()] + [p for p in paths if isinstance(_parent(data, p + ("x",)), dict)]
            where = draw(st.sampled_from(containers))
            key = draw(_KEYS)
            _parent(data, where + (key,))[key] = draw(JUNK)
            done.append(("add", where + (key,)))
            continue
        path = draw(st.sampled_from(paths))
        parent, key = _parent(data, path), path[-1]
        old = parent[key]
        if operation == "delete":
            del parent[key]
        elif operation == "scale" and isinstance(old, (int, float)) and not isinstance(old, bool):
            parent[key] = old * draw(st.sampled_from([-1, 0, 1e12, -1e12, 1e-12, 1e300]))
        else:
            operation = "replace"
            parent[key] = draw(JUNK)
        done.append((operation, path, old))
    return label, data, done


# ------------------------------------------------------------------ the rules

def _non_finite(node, path=()):
    """The path of a NaN or infinite number in a resolved spec, or None."""
    if isinstance(node, float) and not math.isfinite(node):
        return path
    children = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, value in children:
        found = _non_finite(value, path + (key,))
        if found is not None:
            return found
    return None


def _at(node, path):
    for part in path:
        if isinstance(node, dict) and part in node or isinstance(node, list) and isinstance(part, int) \
                and part < len(node):
            node = node[part]
        else:
            raise KeyError(path)
    return node


def _at_or_none(node, path):
    try:
        return _at(node, path)
    except KeyError:
        return None


def _named(path) -> list:
    """Names a message about ``path`` may give: its keys (the field, its sections)."""
    return [str(part) for part in path if isinstance(part, str)]


def check(data, mutations, folder: Path) -> str:
    """Load one mutant; ``"valid"`` or ``"refused"``, or an AssertionError naming the broken rule."""
    spec_path = folder / "case.yaml"
    try:
        text = yaml.safe_dump(data, sort_keys=False, allow_unicode=False)
    except yaml.YAMLError:
        return "not dumpable"
    spec_path.write_text(text)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            case = load_case(spec_path)
        # Nothing on stderr beside the answer but the deprecation notes (a warning is a line the CLI prints).
        others = [f"{w.category.__name__}: {w.message}" for w in caught
                  if not issubclass(w.category, SpecDeprecationWarning)]
        assert not others, (others, mutations)
    except UserError as error:
        message = str(error)
        assert message.startswith(str(spec_path)), message
        words = set(re.findall(r"\w+", message))
        names = {name for m in mutations for name in _named(m[1])}
        # The field (or a section holding it) is named; a YAML-level refusal names a line.
        assert words & names or re.search(r"\bline \d+", message), (message, mutations)
        shown = message  # less the user's own keys and values, which it may echo (a key named dict_type)
        for mutation in mutations:
            for part in [*mutation[1], *mutation[2:]]:
                shown = shown.replace(str(part), "") if str(part) else shown
        assert not INTERNALS.search(shown), message
        # A line per problem, each starting with its field: one for a single scalar put in or a key taken out.
        first, *more = message.splitlines()
        assert all(re.match(r"  \w+[.\[: ]", line) for line in more), message
        if len(mutations) == 1 and not isinstance(_at_or_none(data, mutations[0][1]), (dict, list)):
            assert not more, (message, mutations)
        return "refused"
    resolved = case.spec.model_dump(mode="json")
    where = _non_finite(case.spec.model_dump())
    assert where is None, f"a non-finite number validated at {where} after {mutations}"
    for mutation in mutations:
        operation, path, *old = mutation
        if operation == "replace" and old and isinstance(old[0], (int, float)) and not isinstance(old[0], bool):
            try:
                new = _at(data, path)
                kept = _at(resolved, path)
            except KeyError:
                continue  # a deprecated key or a parameter set moved it
            if isinstance(new, bool):
                assert isinstance(kept, bool) or not isinstance(kept, (int, float)), \
                    f"{path}: {new!r} read as the number {kept!r}"
    return "valid"


@settings(max_examples=CI_EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutants())
def test_a_mutated_spec_validates_or_is_refused_in_one_clear_line(mutant):
    label, data, mutations = mutant
    with tempfile.TemporaryDirectory() as folder:
        try:
            check(data, mutations, Path(folder))
        except AssertionError:
            raise
        except Exception as error:  # anything but a UserError is a bug of the spec layer
            raise AssertionError(f"{label} after {mutations}: {type(error).__name__}: {error}") from error


# A few mutants through the real command: one line on stderr and exit 2, or exit 0.
CLI_CASES = [
    {"load": {"attached_mass_kg": math.nan}},
    {"signal": {"kind": "multistep", "levels": [0, True, 1]}},
    {"solver": {"step_s": -math.inf}},
    {"circuit": {"configuration": "two"}},
    {"circuit": {"configuration": 1, "pump": [[{"a": None}]]}},
    {"closed_loop": {"controller": {"gain": 1e308, "zeros_rad_s": ["x"]}}},
]


def test_a_handful_through_validate_exit_2_with_one_line_and_no_traceback(tmp_path):
    for number, overrides in enumerate(CLI_CASES):
        data = {"circuit": {"configuration": 1}, **overrides}
        spec = tmp_path / f"case{number}.yaml"
        spec.write_text(yaml.safe_dump(data))
        done = subprocess.run([sys.executable, "-m", "hydrosize", "validate", str(spec)], capture_output=True,
                              text=True, timeout=60)
        assert "Traceback" not in done.stderr, done.stderr
        assert done.returncode == 2, (overrides, done.returncode, done.stderr)
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {spec}"), done.stderr
