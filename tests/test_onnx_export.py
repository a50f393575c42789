"""`simcar export-model`: the ONNX graph gives the NumPy predictor's numbers on real windows."""
from __future__ import annotations

import json

import numpy as np
import pytest

onnx = pytest.importorskip("onnx", reason="export-model needs the 'onnx' extra (onnx)")
pytest.importorskip("onnxruntime", reason="the parity check needs the 'onnx' extra (onnxruntime)")

from simcar.cli import main as cli_main  # noqa: E402
from simcar.errors import SimcarError  # noqa: E402
from simcar.learn.nn.artifact import load_artifact, save_artifact  # noqa: E402
from simcar.learn.nn.infer import OnlinePredictor  # noqa: E402
from simcar.learn.nn.onnx_export import (INPUT, OUTPUT, build_model, check_parity, export_onnx,  # noqa: E402
                                         log_feature_windows, session)
from simcar.learn.nn.train import train_model  # noqa: E402
from simcar.logs import read_log  # noqa: E402
from simcar.resources import models_dir  # noqa: E402

PARITY_RAD = 1e-6


def model_dir(name: str):
    return models_dir() / name


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("sim") / "uturn.parquet"
    assert cli_main(["drive", "--track", "rfs_uturn", "--out", str(path)]) == 0
    return read_log(path)


@pytest.mark.parametrize("name", ("tdnn", "tdnn_paper"))
def test_committed_models_match_numpy(name, sim_log, tmp_path):
    art, path = export_onnx(model_dir(name), tmp_path / f"{name}.onnx")
    windows = log_feature_windows(art, [sim_log])
    check = check_parity(art, path, windows)
    assert check["windows"] == len(sim_log) - art.spec.taps + 1
    assert check["max_abs_diff_rad"] < PARITY_RAD
    assert check["max_abs_prediction_rad"] > 0.1            # the windows exercise the network, not zeros
    assert 0 < check["latency_median_s"] < 0.01
    meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert json.loads(meta["features"]) == list(art.features)
    assert int(meta["taps"]) == art.spec.taps and int(meta["horizon_ticks"]) == art.horizon_ticks


def test_onnx_equals_the_online_predictor_tick_by_tick(sim_log, tmp_path):
    """What a car's node does: the last `taps` rows in, one prediction out, every tick."""
    art, path = export_onnx(model_dir("tdnn_paper"), tmp_path / "p.onnx")
    sess, online = session(path), OnlinePredictor(art)
    data = np.stack([sim_log[f] for f in art.features], axis=1)
    diffs = []
    for k in range(len(sim_log)):
        want = online.step({f: sim_log[f][k] for f in art.features})
        if k >= art.spec.taps - 1:
            got = sess.run([OUTPUT], {INPUT: data[None, k - art.spec.taps + 1:k + 1]})[0][0]
            diffs.append(abs(got - want))
    assert len(diffs) == len(sim_log) - art.spec.taps + 1 and max(diffs) < PARITY_RAD


@pytest.mark.parametrize("arch", ("narx", "bp"))
def test_other_mlp_archs(arch, sim_log, tmp_path):
    art = train_model([sim_log], arch, ["paper"], horizon=4, ensemble=2, max_epochs=2)
    model = save_artifact(art, tmp_path / arch)
    art, path = export_onnx(model, tmp_path / f"{arch}.onnx")
    check = check_parity(art, path, log_feature_windows(art, [sim_log]))
    assert check["max_abs_diff_rad"] < PARITY_RAD
    inputs = [i.name for i in onnx.load(str(path)).graph.input]
    assert inputs == ([INPUT, "past_errors"] if arch == "narx" else [INPUT])


def test_lstm_is_refused_in_one_line(sim_log, tmp_path):
    art = train_model([sim_log], "lstm", ["paper"], taps=3, horizon=4, ensemble=1, max_epochs=1)
    with pytest.raises(SimcarError, match="lstm model cannot be exported"):
        build_model(art)


def test_cli(sim_log, tmp_path, capsys):
    out = tmp_path / "m.onnx"
    args = ["export-model", str(model_dir("tdnn_paper")), "--onnx", str(out), "--check", str(sim_log.path), "--json"]
    assert cli_main(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["check"]["max_abs_diff_rad"] < PARITY_RAD and out.stat().st_size == result["bytes"]
    assert cli_main(args) == 2 and "already exists" in capsys.readouterr().err
    assert cli_main(["export-model", str(model_dir("tdnn")), "--onnx", str(tmp_path / "x.onnx"), "--check",
                     str(tmp_path / "none.parquet")]) == 2
    assert "does not exist" in capsys.readouterr().err and not (tmp_path / "x.onnx").exists()
    assert load_artifact(model_dir("tdnn_paper")).features == tuple(json.loads(result["features"]))
