"""NumPy inference: equals the torch networks, the online predictor equals batch prediction,
it runs without torch, and its step allocates nothing per member (speed: `make bench`)."""
import math
import subprocess
import sys

import numpy as np
import pytest

from simcar.learn.nn.artifact import save_artifact
from simcar.learn.nn.data import whole_windows
from simcar.learn.nn.infer import OnlinePredictor, forward_standardised, load_predictor, predict_windows
from simcar.learn.nn.synthetic import synth_columns, synth_logs
from simcar.learn.nn.train import train_model

LOGS = synth_logs(n_logs=2, n_rows=400)   # > 256 + taps rows: the predictor's row buffer moves to its front


@pytest.fixture(scope="module", params=["tdnn", "bp", "narx", "lstm", "linear", "arx"])
def art(request):
    return train_model(LOGS, request.param, ensemble=3, max_epochs=1, horizon=4)


def test_numpy_forward_equals_torch(art):
    import torch
    from simcar.learn.nn.nets import forward, prepare
    w = whole_windows(LOGS, art.features, art.spec.taps, art.spec.error_taps, 4)
    x, e = art.normalisation.inputs(w)
    with torch.no_grad():
        ref = forward(art.spec, {k: torch.as_tensor(v) for k, v in art.params.items()},
                      prepare(art.spec, torch.as_tensor(x), torch.as_tensor(e))).numpy()
    np.testing.assert_allclose(forward_standardised(art, x, e), ref, atol=1e-9, rtol=0)


def test_online_predictor_equals_batch_prediction(art, tmp_path):
    pred = load_predictor(save_artifact(art, tmp_path / "m"))
    assert pred.features == art.features and pred.horizon_ticks == 4 and pred.sample_period_s == 0.05
    log = LOGS[1]
    w = whole_windows([log], art.features, art.spec.taps, art.spec.error_taps, 4)
    batch = predict_windows(art, w)
    for attempt in range(2):            # reset() gives the same sequence again
        pred.reset()
        out = np.array([pred.step({c: log.columns[c][k] for c in log.columns}) for k in range(len(log))])
        assert np.all(np.isnan(out[:art.spec.span - 1]))
        np.testing.assert_allclose(out[w.row], batch, atol=1e-6, rtol=0)


def test_infer_does_not_import_torch():
    code = "import sys, simcar.learn.nn.infer; sys.exit('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_online_step_allocates_nothing_that_grows_with_the_members():
    """The ensemble's step is three dense products into preallocated buffers: tracemalloc's peak over
    many steps is the same small amount for 10 and for 40 members (no per-member array)."""
    import tracemalloc
    cols = synth_columns(400, seed=9)
    peaks = []
    for members in (10, 40):
        pred = OnlinePredictor(train_model(LOGS, "tdnn", ensemble=members, max_epochs=1, horizon=4))
        rows = [{f: float(cols[f][k]) for f in pred.features} for k in range(400)]
        for row in rows[:50]:
            pred.step(row)
        tracemalloc.start()
        for row in rows[50:]:
            pred.step(row)
            assert math.isfinite(pred.last_spread_rad)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] < peaks[0] + 1024 and peaks[0] < 8 * 1024


def test_spread_is_the_members_population_std():
    art = train_model(LOGS, "tdnn", ensemble=5, max_epochs=1, horizon=4)
    pred = OnlinePredictor(art)
    log = LOGS[0]
    for k in range(len(log)):
        pred.step({c: log.columns[c][k] for c in log.columns})
    members = pred._members
    assert pred.last_spread_rad == pytest.approx(float(np.std(members)), rel=1e-9, abs=1e-15)
