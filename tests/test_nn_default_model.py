"""The committed default model: loads, matches its model.json, and (when the default collection
it was trained on is present) reproduces its stored test metrics."""
import json
from pathlib import Path

import numpy as np
import pytest

from simcar.learn.nn.artifact import load_artifact
from simcar.learn.nn.data import FEATURE_PRESETS
from simcar.learn.nn.infer import load_predictor
from simcar.learn.nn.synthetic import synth_columns
from simcar.resources import default_model_dir

ROOT = Path(__file__).resolve().parents[1]
MODEL = default_model_dir()
COLLECT = ROOT / "data" / "collect"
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


def test_default_model_reproduces_its_test_metrics_on_its_training_logs():
    from simcar.learn.training_logs import load_logs, log_fingerprint, logs_fingerprint
    from simcar.learn.nn.evaluate import evaluate_model
    art = load_artifact(MODEL)
    if not COLLECT.exists():
        pytest.skip("data/collect not present")
    cols = art.training["fingerprint_columns"]
    logs = load_logs([COLLECT], [c for c in cols if c != "t"])
    if logs_fingerprint([log_fingerprint(lg, cols) for lg in logs]) != art.training["fingerprint"]:
        pytest.skip("data/collect is not the collection models/tdnn was trained on")
    result = evaluate_model(art, logs)["one_step"]["all"]
    assert result["n"] == art.metrics["test"]["all"]["n"]
    assert result["cc"] == pytest.approx(art.metrics["test"]["all"]["cc"], abs=1e-9)
