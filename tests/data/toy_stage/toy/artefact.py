"""The ``toy.h5`` layout and figure."""
from hydrosize.toy.result import ToyResult


def fill(f, result):
    f.attrs["scaled_peak_m_s"] = result.scaled_peak_m_s


def read(f, spec):
    return ToyResult(spec=spec, scaled_peak_m_s=float(f.attrs["scaled_peak_m_s"]))


def figure(result):
    from matplotlib.figure import Figure

    fig = Figure()
    fig.add_subplot().bar(["peak"], [result.scaled_peak_m_s])
    return fig
