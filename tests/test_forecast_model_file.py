"""The NARX model file: round trip, and every kind of bad file refused with one clear error."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from forecast_helpers import HEAT_SPEC, random_model

from packtherm.drivers.model_file import load_model, save_model
from packtherm.models.forecast.model_arrays import ModelFileError
from packtherm.models.forecast.network import NarxSpec


def _saved(tmp_path):
    model = random_model(NarxSpec(**HEAT_SPEC, thermal_mass_j_per_k=693.2), seed=4)
    path = tmp_path / "m.npz"
    save_model(model, path)
    return model, path


def _rewrite(path, **changes):
    """Rewrite a model file with some arrays replaced (None: removed)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    with path.open("wb") as f:
        np.savez(f, **arrays)


def test_round_trip_is_exact(tmp_path):
    model, path = _saved(tmp_path)
    back = load_model(path)
    assert back.spec == model.spec
    for k in ("w1", "b1", "w2"):
        np.testing.assert_array_equal(getattr(back, k), getattr(model, k))
    assert back.b2 == model.b2 and back.norm.fb_std == model.norm.fb_std
    np.testing.assert_array_equal(back.norm.in_std, model.norm.in_std)
    assert back.metadata == {"test": True}
    x = np.random.default_rng(1).normal(size=(5, model.spec.n_regressors))
    np.testing.assert_array_equal(back.predict_rows(x), model.predict_rows(x))


def _meta(path):
    with np.load(path, allow_pickle=False) as z:
        return json.loads(str(z["meta"]))


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(w1=np.zeros((7, 3))), "array 'w1' has shape (7, 3), the spec needs (7, 11)"),
        (dict(b1=None), "missing array(s) b1"),
        (dict(in_std=np.array([1.0, 1, 0, 1, 1])), "'in_std' must be positive"),
        (dict(w2=np.full(7, np.nan)), "array 'w2' contains NaN"),
        (dict(b1=np.arange(7)), "array 'b1' is int64, not floating point"),
        (dict(meta=None), "missing 'meta'"),
        (dict(meta=np.array("{not json")), "'meta' is not valid JSON"),
        (
            dict(meta=np.array(json.dumps({"schema": "other/1"}))),
            "schema must be 'packtherm.narx/1'",
        ),
    ],
)
def test_malformed_arrays_are_rejected(tmp_path, change, message):
    _, path = _saved(tmp_path)
    _rewrite(path, **change)
    with pytest.raises(ModelFileError) as err:
        load_model(path)
    assert str(path) in str(err.value) and message in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("inputs", ["current_cell_a", "bogus"], "unknown input(s) bogus"),
        ("feedback_delays", [0], "feedback_delays must be increasing integers >= 1"),
        ("input_delays", [2, 1], "input_delays must be increasing"),
        ("form", "magic", "form must be one of"),
        ("thermal_mass_j_per_k", None, "the heat form needs thermal_mass_j_per_k"),
        ("hidden", "seven", "spec:"),
    ],
)
def test_malformed_spec_is_rejected(tmp_path, field, value, message):
    _, path = _saved(tmp_path)
    meta = _meta(path)
    meta["spec"][field] = value
    _rewrite(path, meta=np.array(json.dumps(meta)))
    with pytest.raises(ModelFileError, match="spec") as err:
        load_model(path)
    assert message in str(err.value)


def test_truncated_corrupt_and_missing_files(tmp_path):
    _, path = _saved(tmp_path)
    data = path.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: len(data) // 2])
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"this is not a model file at all")
    for bad in (cut, junk, tmp_path / "absent.npz"):
        with pytest.raises(ModelFileError) as err:
            load_model(bad)
        assert str(bad) in str(err.value)


def test_a_pickle_inside_is_never_unpickled(tmp_path):
    _, path = _saved(tmp_path)

    class Boom:
        def __reduce__(self):
            return (pytest.fail, ("unpickled!",))

    evil = np.empty(1, dtype=object)
    evil[0] = Boom()
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    with zipfile.ZipFile(path, "w") as zf:
        for k, v in arrays.items():
            with zf.open(f"{k}.npy", "w") as f:
                np.lib.format.write_array(f, v if k != "w1" else evil, allow_pickle=True)
    with pytest.raises(ModelFileError, match="refused"):
        load_model(path)  # and pytest.fail never ran
