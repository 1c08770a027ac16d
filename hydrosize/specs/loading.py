"""Reading a case spec file: YAML as an engineer writes it, one readable line per problem."""
from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Optional

import yaml
from pydantic import BaseModel, ValidationError

from hydrosize.errors import SpecError
from hydrosize.specs.base import SpecDeprecationWarning
from hydrosize.specs.case import CaseSpec
from hydrosize.specs.circuit import CbvCircuitSpec, PocvCircuitSpec
from hydrosize.specs.signal import ChirpSignal, CsvSignal, MultistepSignal, SquareSignal, StepSignal

class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, reading ``1e5`` as a float as an engineer means it
    (YAML 1.1 only takes ``1.0e+5``), and refusing a key given twice in one
    mapping (PyYAML keeps the last one without a word)."""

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


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"""),
    list("-+0123456789"),
)


def _format_location(loc) -> str:
    # Discriminated unions put the tag (1, 2, 'chirp', ...) in the path; drop it.
    parts = []
    for i, part in enumerate(loc):
        if isinstance(part, int) and i > 0 and loc[i - 1] in ("circuit",):
            continue
        if isinstance(part, str) and i > 0 and loc[i - 1] == "signal" and part in {
                "step", "square", "multistep", "chirp", "csv"}:
            continue
        parts.append(f"[{part}]" if isinstance(part, int) else part)
    return ".".join(parts).replace(".[", "[") or "(top level)"


def _allowed_keys(loc) -> list[str]:
    """Field names allowed at the mapping that holds ``loc[-1]``."""
    model = CaseSpec
    for part in loc[:-1]:
        field = model.model_fields.get(part) if isinstance(part, str) else None
        if field is None:
            if part in (1, 2):
                model = PocvCircuitSpec if part == 1 else CbvCircuitSpec
                continue
            tags = {"step": StepSignal, "square": SquareSignal, "multistep": MultistepSignal,
                    "chirp": ChirpSignal, "csv": CsvSignal}
            if part in tags:
                model = tags[part]
                continue
            return []
        annotation = field.annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            model = annotation
        else:
            model = None
            for candidate in getattr(annotation, "__args__", ()):
                if isinstance(candidate, type) and issubclass(candidate, BaseModel):
                    model = candidate
            if model is None:
                return []
    return list(model.model_fields)


def format_validation_error(error: ValidationError, source: str) -> str:
    """One readable line per problem, naming the field path and what is allowed."""
    lines = []
    for item in error.errors():
        loc = item["loc"]
        where = _format_location(loc)
        if item["type"] == "extra_forbidden":
            allowed = ", ".join(_allowed_keys(loc))
            lines.append(f"{where}: unknown key; allowed here: {allowed}")
        elif item["type"] == "missing":
            lines.append(f"{where}: required field is missing")
        else:
            message = item["msg"].removeprefix("Value error, ")
            got = item.get("input")
            shown = "" if isinstance(got, (dict, list)) or got is None else f" (got {got!r})"
            # Whole-spec checks name their own fields.
            lines.append(f"{message}{shown}" if not loc else f"{where}: {message}{shown}")
    return f"{source}: invalid spec\n  " + "\n  ".join(lines)


def parse_yaml_text(text: str, source: str) -> dict:
    """Parse YAML text into a mapping, raising :class:`SpecError` if it is not one."""
    try:
        data = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise SpecError(f"{source}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(data, dict):
        raise SpecError(f"{source}: a spec must be a YAML mapping of sections (circuit, load, signal, ...)")
    return data


def load_case(path) -> "LoadedCase":
    """Read and validate a case spec file.

    Raises
    ------
    SpecError
        The file is missing, is not YAML, or does not validate; the message
        names the file, the field and what is allowed.
    """
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: spec file not found")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(f"{path}: cannot read spec file ({exc})") from None
    data = parse_yaml_text(text, str(path))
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
        if not issubclass(w.category, SpecDeprecationWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return LoadedCase(spec=spec, path=path)


def as_loaded_case(case) -> "LoadedCase":
    """A :class:`LoadedCase` from either a loaded case or a bare :class:`CaseSpec`
    (whose relative paths are then taken from the working folder)."""
    if isinstance(case, LoadedCase):
        return case
    if isinstance(case, CaseSpec):
        return LoadedCase(case)
    raise TypeError(f"expected a LoadedCase or a CaseSpec, got {type(case).__name__}")


class LoadedCase:
    """A validated spec together with the file it came from (for relative paths)."""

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

    def with_circuit(self, circuit, source: str) -> "LoadedCase":
        """This case (same file, same other sections) on another circuit.

        Raises
        ------
        SpecError
            The rest of the case does not validate with that circuit; the message names ``source``.
        """
        try:
            spec = CaseSpec.model_validate({**self.spec.model_dump(), "circuit": circuit.model_dump()})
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
