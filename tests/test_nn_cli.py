"""`simcar train` on the command line: a tiny run writes a model directory; every bad input
exits 2 with one line and leaves existing outputs alone."""
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from simcar.cli import main
from simcar.logs import write_log
from simcar.learn.nn.data import FEATURE_PRESETS
from simcar.learn.nn.synthetic import synth_columns, synth_meta, write_synth_logs

TINY = ["--ensemble", "2", "--epochs", "2", "--horizon", "0.2"]


@pytest.fixture(scope="module")
def logs_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("logs")
    write_synth_logs(folder, n_logs=2, n_rows=400)
    return folder


def test_train_writes_default_out_dir_and_refuses_to_overwrite(logs_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["train", str(logs_dir)] + TINY) == 0
    meta = json.loads((tmp_path / "models" / "tdnn" / "model.json").read_text())
    assert meta["arch"] == "tdnn" and meta["ensemble"] == 2 and meta["horizon_ticks"] == 4
    assert tuple(meta["features"]) == FEATURE_PRESETS["default"]
    before = (tmp_path / "models" / "tdnn" / "weights.safetensors").read_bytes()
    capsys.readouterr()
    assert main(["train", str(logs_dir), "--seed", "5"] + TINY) == 2
    assert "--force" in capsys.readouterr().err
    assert (tmp_path / "models" / "tdnn" / "weights.safetensors").read_bytes() == before
    assert main(["train", str(logs_dir), "--seed", "5", "--force"] + TINY) == 0
    assert (tmp_path / "models" / "tdnn" / "weights.safetensors").read_bytes() != before


def _write(path, cols, period=0.05):
    write_log(path, cols, synth_meta(period_s=period))
    return str(path)


@pytest.mark.parametrize("args, message", [
    (["--arch", "gru"], "unknown architecture 'gru'"),
    (["--features", "vx", "warp_drive"], "unknown feature 'warp_drive'"),
    (["--ensemble", "0"], "at least 1"),
    (["--horizon", "0.07"], "whole positive number"),
    (["--arch", "bp", "--taps", "5"], "current inputs only"),
    (["--taps", "0"], "at least 1"),
])
def test_bad_arguments_exit_2(logs_dir, tmp_path, capsys, args, message):
    out = tmp_path / "m"
    assert main(["train", str(logs_dir), "--out", str(out), "--epochs", "1"] + args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_bad_logs_exit_2(tmp_path, capsys):
    cols = synth_columns(400)
    nan = dict(cols, vx=np.where(np.arange(400) == 7, np.inf, cols["vx"]))
    cases = {
        "NaN/inf": [_write(tmp_path / "nan.parquet", nan)],
        "rows": [_write(tmp_path / "short.parquet", {k: v[:40] for k, v in cols.items()})],
        "mix sample periods": [_write(tmp_path / "a.parquet", cols),
                               _write(tmp_path / "b.parquet", dict(cols, t=np.arange(400) * 0.1), period=0.1)],
        "does not exist": [str(tmp_path / "nowhere.parquet")],
    }
    table = pq.read_table(tmp_path / "a.parquet").drop(["yaw_rate_des"])
    pq.write_table(table, tmp_path / "lacking.parquet")
    cases["yaw_rate_des"] = [str(tmp_path / "lacking.parquet")]
    for message, paths in cases.items():
        assert main(["train", *paths, "--out", str(tmp_path / "m")] + TINY) == 2, message
        assert message in capsys.readouterr().err
        assert not (tmp_path / "m").exists()
