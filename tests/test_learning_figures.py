"""Learning figures (learning curve, held-out prediction, size curve) and the random-part ceiling."""
import json
import math

import pytest

from simcar.config import SimConfig
from simcar.learn.nn.learning import learning_report, random_ceiling
from simcar.learn.nn.synthetic import synth_logs
from simcar.learn.nn.train import train_model


def test_ceiling_from_the_actuator_random_part():
    cfg = SimConfig().replace("actuator", model="dead_time").to_dict()
    blind = random_ceiling(cfg, 4, 0.05, 0.09, sees_measured_angle=False)
    assert blind["random_std_rad"] == pytest.approx(math.hypot(0.04, 0.004))
    assert blind["ce"] == pytest.approx(1 - (0.04 ** 2 + 0.004 ** 2) / 0.09)
    eps = random_ceiling(SimConfig().to_dict(), 4, 0.05, 0.09, sees_measured_angle=False)   # the default EPS plant
    assert eps["random_std_rad"] == pytest.approx(math.hypot(0.01, 0.004))
    assert blind["cc"] == pytest.approx(math.sqrt(blind["ce"]))
    seeing = random_ceiling(cfg, 4, 0.05, 0.09, sees_measured_angle=True)
    assert seeing["ce"] > blind["ce"]       # the disturbance carries over the horizon
    cfg["actuator"].update(disturbance_std_rad=0.0, measurement_noise_std_rad=0.0)
    assert random_ceiling(cfg, 4, 0.05, 0.09, False)["ce"] == 1.0


def test_the_ceiling_is_never_below_the_committed_models_own_held_out_score():
    """The default model's test CE against the ceiling of the plant its logs were made with (the test
    runs' target variance from the stored RMSE and CE: var = RMSE^2 / (1 - CE))."""
    from simcar.learn.nn.artifact import load_artifact
    from simcar.resources import default_model_dir
    art = load_artifact(default_model_dir())
    test = art.metrics["test"]["all"]
    var = test["rmse"] ** 2 / (1.0 - test["ce"])
    cfg = SimConfig().to_dict()
    cfg["actuator"].update(art.trained_on["actuator"])
    ceiling = random_ceiling(cfg, art.horizon_ticks, art.sample_period_s, var, sees_measured_angle=False)
    assert ceiling["ce"] >= test["ce"] and ceiling["cc"] >= test["cc"]


def test_learning_report_writes_three_figures_and_a_size_curve(tmp_path):
    logs = synth_logs(5, 300)
    for lg, split in zip(logs, ["train", "train", "train", "val", "test"]):
        lg.meta.update(split=split, config=SimConfig().to_dict())
    art = train_model(logs, "tdnn", ensemble=2, max_epochs=3, horizon=4)
    assert len(art.training["train_loss_per_epoch"]) == art.training["epochs_run"] == 3
    report = learning_report(art, logs, tmp_path, size_sizes=(100, 400), ensemble=1, epochs=2)
    for name in ("learning_curve.png", "heldout_prediction.png", "size_curve.png"):
        assert (tmp_path / name).stat().st_size > 1000
    sizes = [r["samples"] for r in report["size_curve"]]
    assert sizes[:2] == [100, 400] and sizes[-1] == art.training["n_train"]
    assert report["heldout_run"] == logs[4].path.name and 0 < report["ceiling"]["all"]["ce"] <= 1
    json.dumps(report)
