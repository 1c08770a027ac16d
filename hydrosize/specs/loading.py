"""Reading a case spec file: YAML as an engineer writes it, one readable line per problem."""
from __future__ import annotations

import re
import types
import typing
import warnings
from pathlib import Path
from typing import Optional

import yaml
from pydantic import BaseModel, ValidationError

from hydrosize.errors import SpecError
from hydrosize.specs.base import SpecDeprecationWarning
from hydrosize.specs.case import CaseSpec

__all__ = ["MAX_SPEC_BYTES", "MAX_SPEC_NESTING", "MAX_SPEC_VALUES", "as_loaded_case", "case_json_schema",
           "format_validation_error", "load_case", "LoadedCase", "parse_yaml_text"]

# Limits on a spec file, far above any real case (the shipped ones are a few kB and
# nest 7 levels): a 44 MB spec once parsed for 240 s in 4 GB, and PyYAML's composer
# recurses once per level, so 600 levels end in a RecursionError.
MAX_SPEC_BYTES = 2_000_000
MAX_SPEC_NESTING = 32
# Aliases can make a short file expand to any size (a "billion laughs"); counted after expansion.
MAX_SPEC_VALUES = 1_000_000


class _Refused(yaml.MarkedYAMLError):
    """Valid YAML, but beyond what a spec may hold (too deep, too many values)."""


class _SpecRules:
    """PyYAML's safe loading, reading ``1e5`` as a float as an engineer means it
    (YAML 1.1 only takes ``1.0e+5``), refusing a key given twice in one
    mapping (PyYAML keeps the last one without a word), and refusing nesting
    deeper than :data:`MAX_SPEC_NESTING` before its recursion runs out."""

    _depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_SPEC_NESTING:
                raise _Refused(problem=f"nested deeper than {MAX_SPEC_NESTING} levels, the most a spec may "
                                       "(the shipped cases nest 7)", problem_mark=self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    f"while reading the mapping at line {seen[key] + 1}", node.start_mark,
                    f"key {key!r} is given twice (lines {seen[key] + 1} and {key_node.start_mark.line + 1})",
                    key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


class _PureLoader(_SpecRules, yaml.SafeLoader):
    """The spec rules on PyYAML's own scanner (where PyYAML is built without libyaml)."""


if yaml.__with_libyaml__:
    from yaml.composer import Composer
    from yaml.constructor import SafeConstructor
    from yaml.cyaml import CParser
    from yaml.resolver import Resolver

    class _LibyamlLoader(_SpecRules, Composer, CParser, SafeConstructor, Resolver):
        """The spec rules on libyaml's events, 5x faster (an artefact's resolved spec is parsed at
        every read); composed here, not in C, so that the nesting limit still holds."""

        def __init__(self, stream):
            CParser.__init__(self, stream)
            Composer.__init__(self)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)

    _LOADERS = (_LibyamlLoader, _PureLoader)
else:  # pragma: no cover - PyYAML built without libyaml
    _LOADERS = (_PureLoader,)
_Loader = _LOADERS[0]

for _loader in _LOADERS:
    _loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"""),
        list("-+0123456789"),
    )


def _unwrap(annotation):
    """The type under ``Annotated[...]`` and ``Optional[...]`` wrappers."""
    while True:
        if typing.get_origin(annotation) is typing.Annotated:
            annotation = typing.get_args(annotation)[0]
        elif _union_members(annotation) is not None and len(_union_members(annotation)) == 1:
            annotation = _union_members(annotation)[0]
        else:
            return annotation


def _union_members(annotation):
    """The members of a union other than ``None``; None if ``annotation`` is no union."""
    if typing.get_origin(annotation) not in (typing.Union, types.UnionType):
        return None
    return [a for a in typing.get_args(annotation) if a is not type(None)]


def _is_model(annotation) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def _tags(model) -> set:
    """The values of a model's ``Literal`` fields (a discriminated union's tags: kind, mode, configuration)."""
    return {value for field in model.model_fields.values()
            if typing.get_origin(field.annotation) is typing.Literal for value in typing.get_args(field.annotation)}


def _names_member(member, part) -> bool:
    """True if ``part`` of an error's location is pydantic's tag or label of union member ``member``."""
    member = _unwrap(member)
    if _is_model(member):
        return part == member.__name__ or part in _tags(member)
    if not isinstance(part, str):
        return False
    origin = typing.get_origin(member) or member
    return part.split("[")[0] == getattr(origin, "__name__", None) or part == str(member)


def _walk(loc):
    """The parts of an error's location the user wrote, and the type found at its end.

    Pydantic puts a union's tag (``chirp``, ``given``, 1) or member label (``float``,
    ``tuple[float, float]``, a class name) in the location; they are no key of the
    YAML, so they are dropped, and the member they name is followed.
    """
    shown, annotation = [], CaseSpec
    for part in loc:
        annotation = _unwrap(annotation)
        members = _union_members(annotation)
        if members is not None:
            member = next((m for m in members if _names_member(m, part)), None)
            if member is not None or isinstance(part, str):
                annotation = member
                continue
        shown.append(part)
        annotation = _child(annotation, part)
    return shown, _unwrap(annotation)


def _child(annotation, part):
    """The type of item ``part`` (a field name, list index or mapping key) of ``annotation``."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if _is_model(annotation) and isinstance(part, str) and part in annotation.model_fields:
        return annotation.model_fields[part].annotation
    if origin is list and args:
        return args[0]
    if origin is tuple and args and isinstance(part, int):
        return args[0] if args[-1] is Ellipsis else (args[part] if part < len(args) else None)
    if origin is dict and len(args) == 2:
        return args[1]
    return None


def _format_location(loc) -> str:
    parts = [f"[{part}]" if isinstance(part, int) else str(part) for part in _walk(loc)[0]]
    return ".".join(parts).replace(".[", "[") or "(top level)"


def _allowed_keys(loc) -> list[str]:
    """Field names allowed at the mapping that holds ``loc[-1]``."""
    annotation = _walk(loc[:-1])[1]
    return list(annotation.model_fields) if _is_model(annotation) else []


def _allowed_tags(loc) -> list:
    """The tags of the discriminated union at ``loc`` (``step``, ``square``, ...)."""
    members = _union_members(_walk(loc)[1]) or []
    return [tag for m in members if _is_model(_unwrap(m)) for tag in sorted(_tags(_unwrap(m)), key=str)]


def _message(item) -> str:
    """What is wrong, in the user's words: no pydantic error type or class name."""
    kind = item["type"]
    if kind == "extra_forbidden":
        return "unknown key; allowed here: " + ", ".join(_allowed_keys(item["loc"]))
    if kind == "missing":
        return "required field is missing"
    if kind in ("model_type", "model_attributes_type", "dict_type", "is_instance_of"):
        return "Input should be a mapping of its fields (key: value)"
    if kind == "tuple_type":
        return "Input should be a pair [low, high]"
    if kind == "union_tag_not_found":
        key = item.get("ctx", {}).get("discriminator", "").strip("'")
        return f"{key} is missing; one of " + ", ".join(str(t) for t in _allowed_tags(item["loc"]))
    if kind == "union_tag_invalid":
        key = item.get("ctx", {}).get("discriminator", "").strip("'")
        tag = str(item.get("ctx", {}).get("tag", ""))
        tag = tag if len(tag) <= 40 else tag[:40] + "..."
        return f"{key} {tag!r} is not one of " + ", ".join(str(t) for t in _allowed_tags(item["loc"]))
    return item["msg"].removeprefix("Value error, ")


def _shown_input(item) -> str:
    got = item.get("input")
    if (item["type"] in ("extra_forbidden", "missing", "union_tag_invalid") or isinstance(got, (dict, list))
            or got is None):
        return ""
    text = repr(got)
    # One line however long the value (a repr never holds a newline).
    return f" (got {text[:60]}...)" if len(text) > 60 else f" (got {text})"


# Pydantic's error types that say only "not of this type" (of a union member, where another
# member's errors go deeper into the value).
_MISMATCHES = {"list_type", "dict_type", "tuple_type", "float_type", "float_parsing", "int_type", "int_parsing",
               "string_type", "bool_type", "model_type", "model_attributes_type", "literal_error", "is_instance_of"}


def format_validation_error(error: ValidationError, source: str) -> str:
    """One readable line per problem, naming the field path and what is allowed.

    A value that fails every member of a union (a coefficient that is neither a
    number nor an interval) is one problem, its messages joined.

    Parameters
    ----------
    error : pydantic.ValidationError
        What the validation raised.
    source : str
        The file or option the spec came from, the lines' prefix.
    """
    items = error.errors()
    shown_at = [tuple(_walk(item["loc"])[0]) for item in items]
    problems = {}
    for item, at in zip(items, shown_at):
        # A union's other members fail at the value itself ("should be a valid list") while
        # the member the value was written for names what is wrong inside it: keep that one.
        if item["type"] in _MISMATCHES and any(len(other) > len(at) and other[:len(at)] == at for other in shown_at):
            continue
        where = _format_location(item["loc"]) if item["loc"] else ""
        messages, _ = problems.setdefault(where, ([], _shown_input(item)))
        message = _message(item)
        if message not in messages:
            messages.append(message)
    lines = []
    for where, (messages, shown) in problems.items():
        message = messages[0] + "".join(", or " + m.removeprefix("Input should be ") for m in messages[1:])
        # Whole-spec and section checks name their own fields (a field, not a word it begins:
        # "unknown key" at a key named u).
        named = not where or re.match(re.escape(where) + r"(?![\w\[])", message) is not None
        lines.append(f"{message}{shown}" if named else f"{where}: {message}{shown}")
    if len(lines) == 1:
        return f"{source}: invalid spec: {lines[0]}"
    return f"{source}: invalid spec\n  " + "\n  ".join(lines)


def _check_expanded(data, source: str):
    """Refuse data that aliases make deeper than :data:`MAX_SPEC_NESTING` or larger
    than :data:`MAX_SPEC_VALUES` values (each alias counted as often as it is used)."""
    count, stack = 0, [(data, 1)]
    while stack:
        value, depth = stack.pop()
        count += 1
        if count > MAX_SPEC_VALUES or depth > MAX_SPEC_NESTING:
            limit = (f"more than {MAX_SPEC_VALUES:,} values" if count > MAX_SPEC_VALUES
                     else f"nesting deeper than {MAX_SPEC_NESTING} levels")
            raise SpecError(f"{source}: its aliases (*name) expand it to {limit}, beyond what a spec may hold")
        children = value.values() if isinstance(value, dict) else value if isinstance(value, list) else ()
        stack.extend((child, depth + 1) for child in children)


def parse_yaml_text(text: str, source: str) -> dict:
    """Parse YAML text into a mapping, raising :class:`SpecError` if it is not one
    (or is nested or aliased beyond the limits a spec may reach).

    Parameters
    ----------
    text : str
        The YAML.
    source : str
        Where it came from, for a message.
    """
    try:
        data = yaml.load(text, Loader=_Loader)
    except _Refused as exc:
        mark = exc.problem_mark
        raise SpecError(f"{source}: line {mark.line + 1}: {exc.problem}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = " ".join(str(getattr(exc, "problem", None) or exc).split())
        if "tag:yaml.org,2002:merge" in problem:
            # The loader is the safe one without merge keys: say so, not "no constructor for a tag".
            raise SpecError(f"{source}: line {mark.line + 1}: a YAML merge key (<<) is not supported in a spec; "
                            f"write the fields out (an anchor and alias of a whole value, &a and *a, work)") from None
        raise SpecError(f"{source}: not valid YAML{where}: {problem}") from None
    if not isinstance(data, dict):
        raise SpecError(f"{source}: a spec must be a YAML mapping of sections (circuit, load, signal, ...)")
    _check_expanded(data, source)
    return data


def _read_spec_text(path: Path) -> str:
    """The text of a spec file no larger than :data:`MAX_SPEC_BYTES`."""
    if not path.is_file():
        raise SpecError(f"{path}: spec file not found")
    try:
        size = path.stat().st_size
        if size > MAX_SPEC_BYTES:
            raise SpecError(f"{path}: {size:,} bytes; a spec file may hold at most {MAX_SPEC_BYTES:,} "
                            f"({MAX_SPEC_BYTES / 1e6:g} MB; large tables belong in the files a spec names, "
                            "e.g. qft.family_from)")
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(f"{path}: cannot read spec file ({exc})") from None


def load_case(path) -> "LoadedCase":
    """Read and validate a case spec file.

    Parameters
    ----------
    path : path-like
        The YAML spec.

    Returns
    -------
    LoadedCase

    Raises
    ------
    SpecError
        The file is missing, larger than :data:`MAX_SPEC_BYTES`, is not YAML
        (or nests deeper than :data:`MAX_SPEC_NESTING`), or does not validate;
        the message names the file, the field and what is allowed.
    """
    path = Path(path)
    data = parse_yaml_text(_read_spec_text(path), str(path))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SpecDeprecationWarning)
        try:
            spec = CaseSpec.model_validate(data)
        except ValidationError as exc:
            raise SpecError(format_validation_error(exc, str(path))) from None
    # Old keys still load; say once per file where each one stands.
    for message in dict.fromkeys(str(w.message) for w in caught if issubclass(w.category, SpecDeprecationWarning)):
        warnings.warn(SpecDeprecationWarning(f"{path}: {message}"), stacklevel=2)
    for w in caught:
        # numpy's overflow warnings from a validator's arithmetic on extreme values are no message
        # for the user (the validator refuses what is wrong); they would be lines beside the error.
        if not issubclass(w.category, (SpecDeprecationWarning, RuntimeWarning)):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return LoadedCase(spec=spec, path=path)


def as_loaded_case(case) -> "LoadedCase":
    """A :class:`LoadedCase` from either a loaded case or a bare :class:`CaseSpec`
    (whose relative paths are then taken from the working folder).

    Parameters
    ----------
    case : LoadedCase or CaseSpec
    """
    if isinstance(case, LoadedCase):
        return case
    if isinstance(case, CaseSpec):
        return LoadedCase(case)
    raise TypeError(f"expected a LoadedCase or a CaseSpec, got {type(case).__name__}")


class LoadedCase:
    """A validated spec together with the file it came from (for relative paths).

    Parameters
    ----------
    spec : CaseSpec
        The validated spec.
    path : Path, optional
        The file it was read from; relative paths in the spec are taken from its
        folder (without one, from the working folder).
    """

    def __init__(self, spec: CaseSpec, path: Optional[Path] = None):
        self.spec = spec
        self.path = path

    @property
    def name(self) -> str:
        if self.spec.name:
            return self.spec.name
        return self.path.stem if self.path else "case"

    @property
    def base_dir(self) -> Path:
        return self.path.parent if self.path else Path.cwd()

    def section(self, name: str, stage: str, docs_page: str):
        """The spec's section ``name``, which stage ``stage`` needs (user guide ``docs_page``).

        Parameters
        ----------
        name : str
            The section (``optimize``).
        stage : str
            The stage that needs it, for the message.
        docs_page : str
            Its user guide, for the message.

        Raises
        ------
        SpecError
            The spec has no such section; the message names the file and the docs page.
        """
        value = getattr(self.spec, name, None)
        if value is None:
            where = self.path or self.name
            raise SpecError(f"{where}: no {name} section; {stage} needs one (see {docs_page})")
        return value

    def with_model_of(self, upstream: CaseSpec, names, source: str) -> "LoadedCase":
        """This case (same file, same other sections) on the model an upstream stage found: its
        circuit, and its values of the fitted ``names`` outside the circuit (``load.arm_mass_kg``).

        Parameters
        ----------
        upstream : CaseSpec
            The spec the upstream stage handed on (``optimised.yaml``, ``calibrated.yaml``).
        names : iterable of str
            The parameters it fitted, as its section names them.
        source : str
            Where ``upstream`` came from, for a message.

        Raises
        ------
        SpecError
            The rest of the case does not validate with that model; the message names ``source``.
        """
        from hydrosize.specs.params import full_path, set_value, value_at

        data = {**self.spec.model_dump(), "circuit": upstream.circuit.model_dump()}
        for path in (full_path(name, upstream) for name in names):
            if not path.startswith("circuit."):
                set_value(data, path, value_at(upstream, path))
        try:
            spec = CaseSpec.model_validate(data)
        except ValidationError as error:
            raise SpecError(format_validation_error(error, source)) from None
        return LoadedCase(spec, self.path)

    def output_dir(self) -> Path:
        if self.spec.output.directory:
            return Path(self.spec.output.directory)
        return Path("runs") / self.name


def case_json_schema() -> dict:
    """JSON schema of the case spec, for editors' YAML completion."""
    schema = CaseSpec.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "hydrosize case spec"
    return schema
