"""A damaged artefact is refused, never used: every stage's artefact kind
(tests/test_stages.py's case, tiny budgets), damaged at random — a dataset
dropped, reshaped or retyped, a NaN written into it, an external or soft link or a
virtual dataset in its place, the spec or the kind attribute taken away or made an
array — is read back by its stage's reader into one UserError naming the file; never
another exception. The one damage read is a NaN where the kind allows one: never where
it declares every value finite (``FINITE``), and nothing that its writer would not
write back the same (the kind's schema is its own writer). The stages that take an
artefact in refuse a damaged one too: a controller with a NaN coefficient before the
loop runs, a family with one before the QFT design, an optimize.h5 of another
configuration naming both."""
import fnmatch
import shutil

import h5py
import numpy as np
import pytest

from hydrosize.errors import UserError
from hydrosize.opmap import OperatingMaps, map_operating_points
from hydrosize.specs import CaseSpec, parse_yaml_text
from hydrosize.stages import BY_NAME
from test_stages import CASE, case_text  # noqa: F401 (a fixture: the case with its calibrate record)

KINDS = ("simulate", "optimize", "identify", "qft-design", "closed-loop", "verify", "calibrate", "codesign",
         "operating-map")
DAMAGES = ("drop", "reshape", "retype", "nan", "external link", "soft link", "virtual")
PER_KIND = 40


@pytest.fixture(scope="module")
def artefacts(tmp_path_factory, case_text):
    folder = tmp_path_factory.mktemp("good")
    spec = CaseSpec.model_validate(parse_yaml_text(case_text, "shape"))
    made = {name: BY_NAME[name].run_function()(spec).write(folder / BY_NAME[name].artefact)
            for name in KINDS if name in BY_NAME}
    made["operating-map"] = map_operating_points([spec], [0.0], [0.03], settle_s=0.2, hold_s=0.3).write(
        folder / "operating_map.h5")
    return made


def _kind(stage):
    return OperatingMaps if stage == "operating-map" else BY_NAME[stage].result_type()


def _datasets(path) -> list:
    names = []
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
    return sorted(names)


def _damage(path, name, damage, elsewhere):
    """Damage dataset ``name``; False if this damage cannot apply to it (a NaN in text)."""
    with h5py.File(path, "r+") as f:
        data = f[name][()]
        if damage == "nan":
            if f[name].dtype.kind not in "fc" or np.size(data) == 0:
                return False
            values = np.array(data, dtype=f[name].dtype, ndmin=1)
            values.flat[len(values.flat) // 2] = np.nan
            f[name][...] = values.reshape(np.shape(data))
            return True
        del f[name]
        if damage == "reshape":
            reshaped = np.stack([np.atleast_1d(data)] * 3) if np.ndim(data) < 2 else np.ravel(data)
            text = reshaped.dtype.kind == "O"       # h5py reads text as objects; it writes it as strings
            f.create_dataset(name, data=reshaped, dtype=h5py.string_dtype() if text else None)
        elif damage == "retype":
            f[name] = np.array(["x"] * max(np.size(data), 1), dtype=h5py.string_dtype())
        elif damage == "external link":
            f[name] = h5py.ExternalLink(str(elsewhere), "/data")
        elif damage == "soft link":
            f[name] = h5py.SoftLink("/" + name.split("/")[0])
        elif damage == "virtual":
            layout = h5py.VirtualLayout(shape=(4,), dtype=float)
            layout[:] = h5py.VirtualSource(str(elsewhere), "data", shape=(4,))
            f.create_virtual_dataset(name, layout)
    return True


@pytest.mark.parametrize("stage", KINDS)
def test_a_damaged_artefact_is_refused_in_one_message_or_read_and_never_a_traceback(artefacts, stage, tmp_path):
    elsewhere = tmp_path / "elsewhere.h5"
    with h5py.File(elsewhere, "w") as f:
        f["data"] = np.arange(4.0)
    good = artefacts[stage]
    names = _datasets(good)
    rng = np.random.default_rng(29)
    cases = [(str(rng.choice(names)), str(rng.choice(DAMAGES))) for _ in range(PER_KIND)]
    cases += [("@spec_yaml", "drop"), ("@kind", "array")]
    refused = 0
    for number, (name, damage) in enumerate(cases):
        path = tmp_path / f"{number}_{good.name}"
        shutil.copy(good, path)
        if name.startswith("@"):
            with h5py.File(path, "r+") as f:
                if damage == "drop":
                    del f.attrs[name[1:]]
                else:
                    f.attrs[name[1:]] = np.array([1.0, 2.0])
        elif not _damage(path, name, damage, elsewhere):
            continue
        kind = _kind(stage)
        must_be_finite = any(fnmatch.fnmatchcase(name, pattern) for pattern in kind.FINITE)
        try:
            kind.read(path)
        except UserError as error:
            assert str(error).startswith(str(path)), (name, damage, error)
            assert "\n" not in str(error), (name, damage, error)
            refused += 1
        except Exception as error:   # anything else is a reader that met damage unguarded
            pytest.fail(f"{stage}: {damage} of {name}: {type(error).__name__}: {error}")
        else:
            # The only damage read is a NaN where the kind allows one (a metric that is undefined):
            # every other change of what the kind's writer writes is refused.
            assert damage == "nan" and not must_be_finite, f"{stage}: {damage} of {name} was read"
    assert refused >= len(cases) // 2, refused


def test_links_and_foreign_storage_are_always_refused(artefacts, tmp_path):
    elsewhere = tmp_path / "elsewhere.h5"
    with h5py.File(elsewhere, "w") as f:
        f["data"] = np.arange(4.0)
    good = artefacts["simulate"]
    for damage, words in (("external link", "external link"), ("soft link", "soft link"), ("virtual", "virtual")):
        path = tmp_path / f"{damage.replace(' ', '_')}.h5"
        shutil.copy(good, path)
        _damage(path, "F_load", damage, elsewhere)   # a series the reader does not check
        with pytest.raises(UserError, match=words):
            BY_NAME["simulate"].result_type().read(path)
    path = tmp_path / "external_storage.h5"
    shutil.copy(good, path)
    with h5py.File(path, "r+") as f:
        del f["F_load"]
        f.create_dataset("F_load", shape=(4,), dtype=float, external=[(str(elsewhere), 0, 32)])
    with pytest.raises(UserError, match="external raw storage"):
        BY_NAME["simulate"].result_type().read(path)


def test_a_nan_in_a_controller_is_refused_before_the_loop_runs(artefacts, tmp_path):
    from hydrosize.closedloop import run_closed_loop

    path = tmp_path / "qft.h5"
    shutil.copy(artefacts["qft-design"], path)
    with h5py.File(path, "r+") as f:
        sos = f["controller/discrete/sos"]
        values = sos[()]
        values[0, 1] = np.nan
        sos[...] = values
    spec = CaseSpec.model_validate(parse_yaml_text(CASE.replace("RECORD", "unused.csv"), "shape"))
    loop = spec.model_copy(update={"closed_loop": spec.closed_loop.model_copy(update={"controller": None})})
    with pytest.raises(UserError, match=r"controller/discrete/sos holds a NaN"):
        run_closed_loop(loop, inputs={"qft-design": path})


def test_a_nan_in_an_identified_family_is_refused_before_the_qft_design(artefacts, tmp_path):
    from hydrosize.qft import design_qft

    path = tmp_path / "identify.h5"
    shutil.copy(artefacts["identify"], path)
    with h5py.File(path, "r+") as f:
        f["family/den"][0, -1] = np.nan
    spec = CaseSpec.model_validate(parse_yaml_text(CASE.replace("RECORD", "unused.csv"), "shape"))
    with pytest.raises(UserError, match=r"family/num or family/den holds a NaN"):
        design_qft(spec, inputs={"identify": path})


@pytest.mark.parametrize("name, damage", [("family/num", "reshape"), ("family/den", "reshape"),
                                          ("family/case_names", "reshape"), ("family/flagged_cases", "reshape"),
                                          ("family/num", "retype"), ("family/den", "retype")])
def test_an_identified_family_reshaped_or_retyped_is_refused_by_the_qft_design(artefacts, tmp_path, name, damage):
    # The part of identify.h5 the design reads is checked as its writer lays it out.
    from hydrosize.qft import design_qft

    path = tmp_path / "identify.h5"
    shutil.copy(artefacts["identify"], path)
    assert _damage(path, name, damage, None)
    spec = CaseSpec.model_validate(parse_yaml_text(CASE.replace("RECORD", "unused.csv"), "shape"))
    with pytest.raises(UserError, match=f"{path}: family/"):
        design_qft(spec, inputs={"identify": path})


def test_an_optimize_artefact_of_another_configuration_is_refused_naming_both(artefacts):
    from hydrosize.optimize import with_optimised_circuit

    other = CaseSpec.model_validate({"circuit": {"configuration": 2}})
    with pytest.raises(UserError, match="sized a configuration 1 circuit, and .* is configuration 2"):
        with_optimised_circuit(other, artefacts["optimize"])


@pytest.mark.parametrize("stage, name", [("simulate", "v"), ("optimize", "optimised/p_A"), ("identify", "family/num")])
def test_a_nan_where_every_value_is_finite_is_refused_naming_the_dataset(artefacts, tmp_path, stage, name):
    path = tmp_path / BY_NAME[stage].artefact
    shutil.copy(artefacts[stage], path)
    assert _damage(path, name, "nan", None)
    with pytest.raises(UserError, match=f"/{name} holds a NaN or an infinity where every value is finite"):
        BY_NAME[stage].result_type().read(path)


@pytest.mark.parametrize("stage, name", [("simulate", "v"), ("simulate", "valves/pocv_a"), ("optimize", "baseline/x")])
def test_a_series_reshaped_is_refused_not_computed_on(artefacts, tmp_path, stage, name):
    path = tmp_path / BY_NAME[stage].artefact
    shutil.copy(artefacts[stage], path)
    assert _damage(path, name, "reshape", None)
    with pytest.raises(UserError, match=f"{name} has shape .* every series is one number per sample of t"):
        BY_NAME[stage].result_type().read(path)


@pytest.mark.parametrize("stage, name", [("optimize", "baseline/v"), ("calibrate", None)])
def test_an_upstream_artefact_is_read_whole_so_its_damage_is_refused_not_its_spec_taken(artefacts, tmp_path,
                                                                                        stage, name):
    from hydrosize.calibrate import with_calibrated_circuit
    from hydrosize.optimize import with_optimised_circuit

    path = tmp_path / BY_NAME[stage].artefact
    shutil.copy(artefacts[stage], path)
    name = name or next(n for n in _datasets(path) if n.startswith("records/"))
    assert _damage(path, name, "drop", None)
    hand_on = with_optimised_circuit if stage == "optimize" else with_calibrated_circuit
    spec = CaseSpec.model_validate(parse_yaml_text(CASE.replace("RECORD", "unused.csv"), "shape"))
    with pytest.raises(UserError, match=f"{path}: a damaged"):
        hand_on(spec, path)


@pytest.mark.long
@pytest.mark.parametrize("stage", KINDS)
def test_every_dataset_dropped_reshaped_or_retyped_is_refused(artefacts, stage, tmp_path):
    # The random test above, for every dataset: a structural damage (drop, reshape, retype in turn,
    # so each kind meets all three) is never read.
    good = artefacts[stage]
    read = []
    for number, name in enumerate(_datasets(good)):
        damage = ("drop", "reshape", "retype")[number % 3]
        path = tmp_path / f"{damage}_{number}.h5"
        shutil.copy(good, path)
        _damage(path, name, damage, None)
        try:
            _kind(stage).read(path)
        except UserError as error:
            assert str(error).startswith(str(path)) and "\n" not in str(error), (name, damage, error)
        else:
            read.append((damage, name))
    assert not read, read
