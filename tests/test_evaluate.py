"""`simcar evaluate`: scores on held-out test blocks and unseen logs, --json, Table II, bad input."""
import json
import shutil

import numpy as np
import pytest

from simcar.cli import main
from simcar.logs import write_log
from simcar.learn.nn.artifact import save_artifact
from simcar.learn.nn.data import log_block_bounds
from simcar.learn.nn.evaluate import evaluate_model
from simcar.learn.nn.synthetic import synth_columns, synth_logs, synth_meta, write_synth_logs
from simcar.learn.nn.train import train_model


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("ev")
    paths = write_synth_logs(root / "logs", n_logs=2, n_rows=500)
    unseen = write_log(root / "unseen.parquet", synth_columns(500, seed=42), synth_meta(seed=42))
    from simcar.learn.training_logs import load_logs
    logs = load_logs(paths, ["steering_wheel_angle_cmd_nominal", "steering_wheel_angle", "vx", "yaw_rate_des"])
    art = train_model(logs, "narx", ensemble=2, max_epochs=3, horizon=4)
    model = save_artifact(art, root / "model")
    return root, paths, unseen, art, model


def test_evaluate_json_scores_test_blocks_of_seen_logs_and_unseen_logs_whole(setup, capsys):
    root, paths, unseen, art, model = setup
    assert main(["evaluate", str(model), str(paths[0]), str(unseen), "--json", "--out", str(root / "o")]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("cc", "ce", "rmse", "fit"):
        assert isinstance(d[key], float)
    seen, whole = d["logs"]
    assert seen["seen_in_training"] and seen["scored_rows"] == list(log_block_bounds(synth_logs(1, 500)[0])["test"])
    assert not whole["seen_in_training"] and whole["scored_rows"] == [0, 500]
    assert "free_run" in d and d["free_run"]["all"]["n"] > 0
    assert (root / "o" / "evaluate.json").exists() and (root / "o" / "predictions.png").exists()


def test_scores_on_training_logs_equal_the_models_own_test_metrics(setup):
    root, paths, unseen, art, model = setup
    from simcar.learn.training_logs import load_logs
    logs = load_logs(paths, art.features + ("steering_wheel_angle_cmd_nominal", "steering_wheel_angle"))
    result = evaluate_model(art, logs)
    mine = {k: v for k, v in result["one_step"]["all"].items()}
    assert mine["n"] == art.metrics["test"]["all"]["n"]
    assert mine["cc"] == pytest.approx(art.metrics["test"]["all"]["cc"], abs=1e-12)


def test_table2_runs_every_cell_and_writes_figures(tmp_path, capsys):
    write_synth_logs(tmp_path / "logs", n_logs=2, n_rows=500)
    out = tmp_path / "t2"
    assert main(["evaluate", "--table2", str(tmp_path / "logs"), "--ensemble", "2", "--epochs", "1",
                 "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    row = {(r["case"], r["samples"], r["network"], r["features"]): r for r in d["rows"]}
    # 2 cases x 2 sizes x (4 paper networks + the 2 linear models, and the TDNN and the linear model on default)
    assert len(d["rows"]) == len(row) == 32
    assert ("curve", 425, "tdnn", "default") in row and ("straight", 5989, "lstm", "paper") in row
    assert ("curve", 425, "arx", "paper") in row and ("curve", 425, "linear", "default") in row
    tdnn = row[("curve", 5989, "tdnn", "paper")]
    assert tdnn["paper_cc"] == 0.981 and tdnn["n_train"] < 5989
    assert row[("curve", 5989, "tdnn", "default")]["paper_cc"] is None
    assert row[("curve", 425, "tdnn", "paper")]["n_train"] == min(425, tdnn["n_train"])
    for name in ("table2.md", "table2.json", "fig8_predictions.png", "fig9_scatter.png"):
        assert (out / name).stat().st_size > 0


def test_bad_model_directories_and_logs_exit_2(setup, tmp_path, capsys):
    root, paths, unseen, art, model = setup
    broken = tmp_path / "broken"
    shutil.copytree(model, broken)
    (broken / "weights.safetensors").write_bytes(b"garbage")
    cols = synth_columns(500)
    fast = write_log(tmp_path / "fast.parquet", dict(cols, t=np.arange(500) * 0.01), synth_meta(period_s=0.01))
    old = tmp_path / "old"
    shutil.copytree(model, old)
    meta = json.loads((old / "model.json").read_text())
    meta["format_version"] = 0
    (old / "model.json").write_text(json.dumps(meta))
    for argv, message in [
        ([str(tmp_path / "missing"), str(unseen)], "does not exist"),
        ([str(broken), str(unseen)], "does not match the hash"),
        ([str(old), str(unseen)], "format version 0"),
        ([str(model), str(fast)], "sample period"),
        ([str(model)], "at least one log"),
    ]:
        assert main(["evaluate", *argv, "--out", str(tmp_path / "o")]) == 2, message
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()
    assert main(["evaluate", "--table2", str(unseen), "--ensemble", "0"]) == 2


def test_table2_gives_the_same_rows_on_two_worker_processes(tmp_path):
    """Each cell trains alone on one torch thread, so the pool changes when, not what."""
    from simcar.learn.nn.evaluate import table2
    from simcar.learn.training_logs import load_logs
    paths = write_synth_logs(tmp_path / "logs", n_logs=2, n_rows=500)
    logs = load_logs(paths, ["steering_wheel_angle_cmd_nominal", "steering_wheel_angle", "vx", "yaw_rate_des"])
    one, two = (table2(logs, ensemble=2, epochs=2, archs=("tdnn", "narx"), workers=k)["rows"] for k in (1, 2))
    assert len(one) == 12      # 2 cases x 2 sizes x (TDNN, NARX, default TDNN)
    for a, b in zip(one, two):
        a.pop("seconds"), b.pop("seconds")
        assert a == b
