"""Training: every architecture learns a delayed signal; the vectorised ensemble equals its
members trained one by one; the same seed gives the same weights."""
import numpy as np
import pytest

from simcar.learn.nn.data import FEATURE_PRESETS, Normalisation, split_windows
from simcar.learn.nn.spec import NetSpec
from simcar.learn.nn.synthetic import synth_logs
from simcar.learn.nn.train import FitSettings, fit_ensemble, fit_members_one_by_one, train_model

LOGS = synth_logs(n_logs=2, n_rows=500)
FEATS = FEATURE_PRESETS["default"]


def _blocks(spec, horizon=4, feats=FEATS):
    blocks = split_windows(LOGS, feats, spec.taps, spec.error_taps, horizon)
    return blocks, Normalisation.fit(blocks["train"])


@pytest.mark.parametrize("arch, epochs", [("tdnn", 6), ("bp", 15), ("narx", 6), ("lstm", 3)])
def test_training_loss_falls_for_every_architecture(arch, epochs):
    feats = FEATS + ("steering_wheel_angle",)   # BP sees the current error: something to learn from
    spec = NetSpec.make(arch, len(feats))
    blocks, norm = _blocks(spec, feats=feats)
    _, history = fit_ensemble(spec, norm, blocks["train"], blocks["train"], [0, 1], FitSettings(epochs, None))
    for before, after in zip(history["initial_val_loss"], history["best_val_loss"]):
        assert after < 0.75 * before


@pytest.mark.parametrize("arch", ["tdnn", "narx"])
def test_vectorised_ensemble_equals_members_trained_alone(arch):
    spec = NetSpec.make(arch, len(FEATS))
    blocks, norm = _blocks(spec)
    settings = FitSettings(4, 2, batch_size=32)
    together, _ = fit_ensemble(spec, norm, blocks["train"], blocks["val"], [5, 6, 7], settings)
    alone = fit_members_one_by_one(spec, norm, blocks["train"], blocks["val"], [5, 6, 7], settings)
    for name in together:
        assert together[name].shape[0] == 3
        np.testing.assert_allclose(together[name], alone[name], rtol=1e-5, atol=1e-6)   # float32 rounding


def test_same_seed_same_weights_other_seed_other_weights():
    a = train_model(LOGS, "tdnn", ensemble=2, seed=3, max_epochs=2, horizon=4)
    b = train_model(LOGS, "tdnn", ensemble=2, seed=3, max_epochs=2, horizon=4)
    c = train_model(LOGS, "tdnn", ensemble=2, seed=4, max_epochs=2, horizon=4)
    assert all(np.array_equal(a.params[k], b.params[k]) for k in a.params)
    assert not np.array_equal(a.params["w1"], c.params["w1"])
    assert a.training["fingerprint"] == b.training["fingerprint"]


def test_train_model_reports_split_and_test_scores():
    art = train_model(LOGS, "narx", ensemble=2, max_epochs=3, horizon=4)
    t = art.training
    assert t["n_train"] > t["n_val"] > 0 and t["n_test"] > 0
    assert art.horizon_ticks == 4 and art.spec.error_taps == art.spec.taps
    assert set(art.metrics) == {"test", "test_free_run", "val_spread_rad"}
    assert 0 < art.metrics["val_spread_rad"]["p50"] <= art.metrics["val_spread_rad"]["p95"] <= art.metrics["val_spread_rad"]["p99"]
    assert art.metrics["test"]["all"]["cc"] > 0.5


def test_packed_ensemble_predicts_as_its_members_and_its_hand_gradient_is_autograds():
    """The packed layout (one wide / block-diagonal matmul per layer) gives every member's own
    prediction, unpacks to the member-major weights, and its backpropagation by hand matches torch's
    autograd through the member-major forward."""
    import torch
    from simcar.learn.nn.nets import PackedMlp, forward, init_ensemble
    spec = NetSpec.make("tdnn", 3)
    params = {k: v.double() for k, v in init_ensemble(spec, [torch.Generator().manual_seed(s) for s in (4, 5, 6)]).items()}
    packed = PackedMlp(params)
    x, y = torch.randn(17, spec.mlp_inputs, dtype=torch.float64), torch.randn(17, dtype=torch.float64)
    torch.testing.assert_close(packed.forward(packed.theta, x).T, forward(spec, params, x), rtol=0, atol=1e-12)
    assert all(torch.equal(packed.unpack(packed.theta)[k], params[k]) for k in params)
    leaves = {k: v.clone().requires_grad_(True) for k, v in params.items()}
    loss = 0.5 * ((forward(spec, leaves, x) - y) ** 2).mean(dim=1).sum()
    loss.backward()
    grad = torch.full_like(packed.theta, float("nan"))
    assert packed.loss_and_grad(packed.theta, x, y, grad) == pytest.approx(float(loss), rel=1e-12)
    unpacked = packed.unpack(grad)
    for k in params:
        torch.testing.assert_close(unpacked[k], leaves[k].grad, rtol=1e-10, atol=1e-12)
    w2 = packed._views(grad)[2]
    assert float((w2 * (1 - packed.masks["w2"])).abs().max()) == 0.0   # nothing flows into the off-block zeros


def test_the_linear_models_are_ridge_fits_whose_penalty_the_validation_runs_choose():
    from simcar.learn.nn.train import RIDGE_LAMBDAS
    linear = train_model(LOGS, "linear", ensemble=5, horizon=4)
    arx = train_model(LOGS, "arx", ensemble=5, horizon=4)
    assert linear.ensemble_size == arx.ensemble_size == 1   # closed form: more members would be copies
    assert arx.spec.error_taps == arx.spec.taps and linear.spec.error_taps == 0
    for art in (linear, arx):
        t = art.training
        assert t["optimizer"] == "ridge" and t["ridge_lambda"] in RIDGE_LAMBDAS
        assert t["best_val_loss"][0] == min(t["ridge_val_loss"].values())
        assert art.metrics["test"]["all"]["cc"] > 0.5
    assert "test_free_run" in arx.metrics and "test_free_run" not in linear.metrics
    # the normal equations hold at the chosen penalty (standardised rows, unpenalised intercept)
    spec = linear.spec
    blocks, norm = _blocks(spec)
    x, e = norm.inputs(blocks["train"])
    rows, y = x.reshape(len(x), -1), norm.target(blocks["train"].y)
    w, b = linear.params["w"][0, :, 0], linear.params["b"][0, 0]
    residual = rows @ w + b - y
    lam = linear.training["ridge_lambda"]
    np.testing.assert_allclose((rows - rows.mean(0)).T @ residual + lam * len(y) * w, 0.0, atol=1e-6 * len(y))
