"""The toy stage's runner."""
from hydrosize.specs import as_loaded_case
from hydrosize.toy.result import ToyResult


def run_toy(case, *, workers=None, progress=None, inputs=None):
    """The case's peak velocity times ``toy.gain``."""
    from hydrosize.simulation import simulate

    case = as_loaded_case(case)
    section = case.section("toy", "toy", "docs/toy.md")
    simulated = simulate(case.spec, base_dir=case.base_dir)
    return ToyResult(spec=case.spec, scaled_peak_m_s=float(abs(simulated.v).max()) * section.gain)
