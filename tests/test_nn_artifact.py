"""Model directories: a round trip predicts bit-identically; corrupt, edited, missing or
incompatible directories are refused with one line; nothing is overwritten without force."""
import json
import shutil

import numpy as np
import pytest

from simcar.errors import SimcarError
from simcar.learn.nn.artifact import check_compatible, load_artifact, save_artifact
from simcar.learn.nn.data import whole_windows
from simcar.learn.nn.infer import predict_windows
from simcar.learn.nn.synthetic import synth_logs
from simcar.learn.nn.train import train_model

LOGS = synth_logs(n_logs=2, n_rows=400)


@pytest.fixture(scope="module")
def art():
    return train_model(LOGS, "tdnn", ensemble=3, max_epochs=2, horizon=4)


@pytest.fixture
def saved(art, tmp_path):
    return save_artifact(art, tmp_path / "m")


def test_round_trip_predicts_bit_identically(art, saved):
    back = load_artifact(saved)
    w = whole_windows(LOGS, art.features, art.spec.taps, 0, 4)
    assert np.array_equal(predict_windows(art, w), predict_windows(back, w))
    assert all(np.array_equal(art.params[k], back.params[k]) for k in art.params)
    meta = json.loads((saved / "model.json").read_text())
    for key in ("arch", "features", "taps", "horizon_ticks", "sample_period_s", "normalisation", "seed",
                "training", "metrics", "simcar_version", "weights_sha256"):
        assert key in meta
    assert meta["training"]["fingerprint"] and meta["ensemble"] == 3


def test_refuses_to_overwrite_without_force(art, saved):
    before = (saved / "model.json").read_bytes()
    with pytest.raises(SimcarError, match="--force"):
        save_artifact(art, saved)
    assert (saved / "model.json").read_bytes() == before
    save_artifact(art, saved, force=True)
    assert load_artifact(saved).ensemble_size == 3
    assert not [p for p in saved.parent.iterdir() if p.name.startswith(".")]   # no temp dirs left


def _edit_json(path, **changes):
    meta = json.loads((path / "model.json").read_text())
    meta.update(changes)
    (path / "model.json").write_text(json.dumps(meta))


@pytest.mark.parametrize("damage, message", [
    (lambda p: (p / "weights.safetensors").unlink(), "lacks weights.safetensors"),
    (lambda p: (p / "model.json").unlink(), "lacks model.json"),
    (lambda p: (p / "model.json").write_text("{not json"), "corrupt model.json"),
    (lambda p: (p / "weights.safetensors").write_bytes(b"\0" * 64), "does not match the hash"),
    (lambda p: _edit_json(p, format_version=99), "format version 99"),
    (lambda p: _edit_json(p, taps=7), "shape"),
    (lambda p: _edit_json(p, arch="gru"), "unknown architecture"),
    (lambda p: _edit_json(p, features=["vx", "nonsense", "vy"]), "features"),
    (lambda p: _edit_json(p, horizon_ticks="soon"), "malformed"),
])
def test_damaged_model_directories_are_refused(saved, damage, message):
    damage(saved)
    with pytest.raises(SimcarError, match=message) as exc:
        load_artifact(saved)
    assert "\n" not in str(exc.value)


def test_missing_directory_and_incompatible_logs(art, tmp_path):
    with pytest.raises(SimcarError, match="does not exist"):
        load_artifact(tmp_path / "nope")
    with pytest.raises(SimcarError, match="sample period"):
        check_compatible(art, sample_period_s=0.01)
    with pytest.raises(SimcarError, match="yaw_rate_des"):
        check_compatible(art, columns={"vx", "steering_wheel_angle_cmd_nominal"})


def test_refuses_to_replace_a_folder_that_is_not_a_model(art, tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "keep.txt").write_text("x")
    with pytest.raises(SimcarError, match="not a model directory"):
        save_artifact(art, tmp_path / "data", force=True)
    assert (tmp_path / "data" / "keep.txt").exists()
    shutil.rmtree(tmp_path / "data")
