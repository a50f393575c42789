"""The committed default model against this machine.

- It loads and matches its model.json.
- Its held-out test runs, driven afresh here (the 8 test runs of the default collection), give the
  committed test scores: exactly where this machine reproduces the logs bit for bit (the per-log
  fingerprints in model.json match), within SCORE_TOLERANCE otherwise.
- `slow` (`make test-slow`): the whole default collection and a retraining from nothing give the
  committed weights byte for byte where the logs' fingerprint and the machine's numerics
  (`simcar.runtime.machine.same_numerics`) match the committed model's, and its held-out scores within
  SCORE_TOLERANCE elsewhere.
"""
import json

import numpy as np
import pytest

from simcar.config import SimConfig
from simcar.experiments.collect import DEFAULT_MINUTES, DEFAULT_TRACKS, collect, plan_runs, run_one, runs_for_minutes
from simcar.learn.nn.artifact import load_artifact
from simcar.learn.nn.data import FEATURE_PRESETS
from simcar.learn.nn.evaluate import evaluate_model
from simcar.learn.nn.infer import load_predictor
from simcar.learn.nn.synthetic import synth_columns
from simcar.learn.training_logs import load_logs, log_fingerprint, logs_fingerprint
from simcar.runtime.machine import same_numerics, signature
from simcar.resources import default_model_dir

MODEL = default_model_dir()
SCORE_TOLERANCE = {"cc": 0.002, "ce": 0.004, "rmse_rel": 0.02}
"""How far the held-out scores may move between machines. Measured: the committed model's test
scores on test runs driven on an AMD EPYC (AVX2) against those stored from an Intel Xeon
(AVX-512) before the tracks avoided NumPy's per-CPU kernels: CC -1.8e-5, CE -3.8e-5, RMSE +0.08 %;
a model retrained on the other machine's collection moves by more (a different last bit in a log
sends Adam down another path): the bound leaves a factor of ~10 on the largest change seen."""


def _default_plan():
    cfg = SimConfig()
    n = runs_for_minutes(list(DEFAULT_TRACKS), DEFAULT_MINUTES, cfg.control.control_period_s)
    return cfg, plan_runs(list(DEFAULT_TRACKS), n, 0)


def _assert_scores_close(got: dict, want: dict) -> None:
    assert got["n"] == want["n"]
    assert got["cc"] == pytest.approx(want["cc"], abs=SCORE_TOLERANCE["cc"])
    assert got["ce"] == pytest.approx(want["ce"], abs=SCORE_TOLERANCE["ce"])
    assert got["rmse"] == pytest.approx(want["rmse"], rel=SCORE_TOLERANCE["rmse_rel"])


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


def test_committed_test_scores_hold_on_this_machine(tmp_path):
    art = load_artifact(MODEL)
    cfg, plan = _default_plan()
    for spec in plan:
        if spec.split == "test":
            run_one(spec, cfg, str(tmp_path))
    cols = art.training["fingerprint_columns"]
    logs = load_logs([tmp_path], [c for c in cols if c != "t"])
    stored = {entry["name"]: entry["fingerprint"] for entry in art.training["logs"]}
    assert sorted(lg.path.name for lg in logs) == sorted(n for n in stored if n.startswith("test_"))
    identical = [lg.path.name for lg in logs if log_fingerprint(lg, cols) == stored[lg.path.name]]
    got = evaluate_model(art, logs)["one_step"]["all"]
    want = art.metrics["test"]["all"]
    print(f"\nheld-out test runs bit-identical to the committed model's: {len(identical)} of {len(logs)}; "
          f"CC {got['cc']:.6f} (committed {want['cc']:.6f}), CE {got['ce']:.6f} ({want['ce']:.6f})")
    if len(identical) == len(logs):
        assert got["cc"] == pytest.approx(want["cc"], abs=1e-12) and got["ce"] == pytest.approx(want["ce"], abs=1e-12)
    _assert_scores_close(got, want)


@pytest.mark.slow
def test_default_model_is_reproduced_from_nothing(tmp_path):
    from simcar.learn.nn.artifact import WEIGHTS_FILE, save_artifact
    from simcar.learn.nn.train import train_model
    from simcar.logs import find_logs, read_log
    art = load_artifact(MODEL)
    cfg, _ = _default_plan()
    out = tmp_path / "c"
    collect(out, list(DEFAULT_TRACKS), runs_for_minutes(list(DEFAULT_TRACKS), DEFAULT_MINUTES,
                                                        cfg.control.control_period_s), cfg, workers=2, progress=False)
    cols = art.training["fingerprint_columns"]
    logs = load_logs([out], [c for c in cols if c != "t"])
    same_logs = logs_fingerprint([log_fingerprint(lg, cols) for lg in logs]) == art.training["fingerprint"]
    retrained = train_model([read_log(p) for p in find_logs([out])])
    save_artifact(retrained, tmp_path / "m", force=True)
    same_machine = same_numerics(signature(), art.training.get("machine", {}))
    print(f"\nlogs bit-identical: {same_logs}; same numerics as the committed model's machine: {same_machine}")
    if same_logs and same_machine:
        assert (tmp_path / "m" / WEIGHTS_FILE).read_bytes() == (MODEL / WEIGHTS_FILE).read_bytes()
    _assert_scores_close(retrained.metrics["test"]["all"], art.metrics["test"]["all"])
