"""The case spec: declarative pydantic models of the YAML files every stage reads.

One file describes one case. Sections: ``circuit`` (configuration 1 or 2 and
all its parameters), ``load``, ``initial``, ``signal``, ``solver``,
``metrics`` and ``output``, and one section per stage (``optimize``,
``identify``, ``qft``, ``closed_loop``, ``verify``). Unknown keys are rejected everywhere.
Every physical field carries its unit in its name. One module per section;
no numerics beyond :mod:`hydrosize.lti`, the floor of the package.
"""
from hydrosize.specs.base import Section, SpecDeprecationWarning, WorkerCount, check_workers
from hydrosize.specs.case import SCHEMA_VERSION, CaseSpec
from hydrosize.specs.identify import IdentifyChirp, IdentifySpec
from hydrosize.specs.loading import (LoadedCase, as_loaded_case, case_json_schema, format_validation_error,
                                     load_case, parse_yaml_text)
from hydrosize.specs.signal import ChirpSignal, MultistepSignal
from hydrosize.specs.transfer_function import TransferFunctionSpec

__all__ = ["SCHEMA_VERSION", "CaseSpec", "ChirpSignal", "IdentifyChirp", "IdentifySpec", "LoadedCase",
           "MultistepSignal", "Section", "SpecDeprecationWarning", "TransferFunctionSpec", "WorkerCount",
           "as_loaded_case", "case_json_schema", "check_workers", "format_validation_error", "load_case",
           "parse_yaml_text"]
