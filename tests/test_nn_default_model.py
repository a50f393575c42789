"""The committed default model: loads, matches its model.json, and is reproduced from nothing:
the default collection, made afresh, is the one it was trained on, its stored test metrics come
back on it, and training on it gives the committed weights byte for byte."""
import json

import numpy as np
import pytest

from simcar.learn.nn.artifact import load_artifact
from simcar.learn.nn.data import FEATURE_PRESETS
from simcar.learn.nn.infer import load_predictor
from simcar.learn.nn.synthetic import synth_columns
from simcar.resources import default_model_dir

MODEL = default_model_dir()
pytestmark = pytest.mark.skipif(not (MODEL / "model.json").exists(), reason="models/tdnn not committed yet")


def test_default_model_loads_and_matches_its_json():
    art = load_artifact(MODEL)
    meta = json.loads((MODEL / "model.json").read_text())
    assert meta["arch"] == art.spec.arch == "tdnn"
    assert tuple(meta["features"]) == art.features == FEATURE_PRESETS["default"]
    assert meta["taps"] == art.spec.taps and meta["horizon_ticks"] == art.horizon_ticks
    assert meta["sample_period_s"] == art.sample_period_s == 0.05
    assert meta["ensemble"] == art.ensemble_size == 10 and meta["seeds"] == list(range(10))
    assert sum(p.stat().st_size for p in MODEL.iterdir()) < 1_000_000
    pred = load_predictor(MODEL)
    cols = synth_columns(100)
    out = [pred.step({f: cols[f][k] for f in pred.features}) for k in range(100)]
    assert np.all(np.isfinite(out[art.spec.span - 1:]))


@pytest.fixture(scope="module")
def default_collection(tmp_path_factory):
    """`simcar collect` on its defaults, into a temporary folder (about 20 s on 2 cores)."""
    from simcar.config import SimConfig
    from simcar.experiments.collect import DEFAULT_MINUTES, DEFAULT_TRACKS, collect, runs_for_minutes
    out = tmp_path_factory.mktemp("collect") / "c"
    cfg = SimConfig()
    collect(out, list(DEFAULT_TRACKS), runs_for_minutes(list(DEFAULT_TRACKS), DEFAULT_MINUTES,
                                                        cfg.control.control_period_s), cfg, workers=2,
            progress=False)
    return out


def test_default_model_reproduces_its_test_metrics_and_weights(default_collection, tmp_path):
    from simcar.learn.nn.artifact import WEIGHTS_FILE, save_artifact
    from simcar.learn.nn.evaluate import evaluate_model
    from simcar.learn.nn.train import train_model
    from simcar.learn.training_logs import load_logs, log_fingerprint, logs_fingerprint
    from simcar.logs import find_logs, read_log
    art = load_artifact(MODEL)
    cols = art.training["fingerprint_columns"]
    logs = load_logs([default_collection], [c for c in cols if c != "t"])
    assert logs_fingerprint([log_fingerprint(lg, cols) for lg in logs]) == art.training["fingerprint"], \
        "the default collection no longer gives the logs the committed model was trained on: retrain it"
    result = evaluate_model(art, logs)["one_step"]["all"]
    assert result["n"] == art.metrics["test"]["all"]["n"]
    assert result["cc"] == pytest.approx(art.metrics["test"]["all"]["cc"], abs=1e-9)
    retrained = train_model([read_log(p) for p in find_logs([default_collection])])
    save_artifact(retrained, tmp_path / "m", force=True)
    assert (tmp_path / "m" / WEIGHTS_FILE).read_bytes() == (MODEL / WEIGHTS_FILE).read_bytes()
