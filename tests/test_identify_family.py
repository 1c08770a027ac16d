"""The family: members, ranges in the form of Tables 6.1/6.2, flagged and
excluded cases, and control.TransferFunction objects."""
import numpy as np

from hydrosize.identify.experiments import ExperimentRecord
from hydrosize.identify.family import build_family
from hydrosize.lti import coefficient_labels
from hydrosize.identify.fit import TransferFunctionFit
from hydrosize.identify import identify_record
from hydrosize.specs import IdentifySpec


def fake_fit(num, den):
    values = np.concatenate([num, den[1:]])
    zeros = np.zeros(values.size)
    return TransferFunctionFit(num=np.array(num, float), den=np.array(den, float), delay_s=0.0, cost=1.0,
                               names=["b1", "b0", "a1", "a0"], values=values, cramer_rao=zeros,
                               insensitivity=zeros, insensitive=zeros.astype(bool), omega_rad_s=zeros, n_points=50)


FITS = [fake_fit([0.1, 1.0], [1, 4.0, 10.0]), fake_fit([0.3, 0.5], [1, 9.0, 40.0]), None,
        fake_fit([0.2, 2.0], [1, 6.0, 20.0])]
NAMES = ["a", "b", "failed", "c"]
FLAGS = [[], ["poor time-domain match: TIC = 0.4 > 0.3"], ["experiment failed: diverged"], []]


def test_ranges_cover_every_member_in_table_form():
    family = build_family(NAMES, FITS, FLAGS)
    assert family.case_names == ["a", "b", "c"] and family.excluded == ["failed"]
    assert set(family.flagged) == {"b", "failed"}
    assert coefficient_labels(1, 2) == ["b1", "b0", "a2", "a1", "a0"] == list(family.ranges)
    assert family.ranges["b1"] == (0.1, 0.3) and family.ranges["a0"] == (10.0, 40.0)
    assert family.ranges["a2"] == (1.0, 1.0)
    plants = family.transfer_functions()
    assert len(plants) == 3
    np.testing.assert_allclose(abs(plants[1](2j)), abs(np.polyval([0.3, 0.5], 2j) / np.polyval([1, 9, 40], 2j)))


def test_exclude_flagged_leaves_flagged_cases_out_of_the_members():
    family = build_family(NAMES, FITS, FLAGS, exclude_flagged=True)
    assert family.case_names == ["a", "c"] and family.excluded == ["b", "failed"]
    assert family.num.shape == (2, 2) and family.den.shape == (2, 3)
    assert family.ranges["a1"] == (4.0, 6.0)


def test_empty_family_keeps_its_shape():
    family = build_family(["x"], [None], [["experiment failed"]])
    assert family.num.shape == (0, 2) and family.den.shape == (0, 3)
    assert np.isnan(family.ranges["b0"][0])


def test_a_failed_experiment_is_flagged_not_fitted():
    empty = np.zeros(0)
    record = ExperimentRecord("m368kg_u4.18V", empty, empty, empty, error="simulation diverged at t = 3 s")
    case = identify_record(record, IdentifySpec())
    assert case.fit is None and case.flags == ["experiment failed: simulation diverged at t = 3 s"]


def test_a_record_drowned_in_noise_is_flagged_for_low_coherence():
    from scipy import signal as sps

    from hydrosize.sim.signals import chirp
    from hydrosize.specs import IdentifyChirp

    t = np.arange(0, 70.0 + 1e-9, 5e-3)
    u = chirp(t, IdentifyChirp(amplitude_v=2.68))
    y = sps.lsim(([0.41138, 1.2564], [1, 14.39, 47.45]), u, t)[1]
    sos = sps.butter(2, 3.0, fs=200, output="sos")  # noise inside the band
    noise = sps.sosfilt(sos, np.random.default_rng(0).standard_normal(t.size))
    y = y + 30 * np.sqrt(np.mean(y ** 2)) * noise / np.sqrt(np.mean(noise ** 2))
    case = identify_record(ExperimentRecord("noisy", t, u, y), IdentifySpec())
    assert any(reason.startswith("low coherence") for reason in case.flags), case.flags
