"""Same seed and config, same outputs: `collect` (also with --workers 2), `train` and `compare`.

Logs are compared by a hash of their data columns and by their metadata, models by their weights
and model.json.
"""
import hashlib
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from simcar.cli import main
from simcar.logs import read_log

from tiny import SHORT_TRACK_TOML, write_track

CONFIG = "[actuator]\ndead_time_s = 0.15\n[run]\nmax_duration_s = 60.0\n"


def _data_hash(path: Path) -> str:
    log = read_log(path)
    h = hashlib.sha256()
    for name in sorted(log.columns):
        h.update(name.encode())
        h.update(np.ascontiguousarray(log.columns[name], dtype="<f8").tobytes())
    return h.hexdigest()


def _logs(folder: Path) -> dict[str, tuple[str, dict]]:
    return {p.name: (_data_hash(p), read_log(p).meta) for p in sorted(folder.glob("*.parquet"))}


def test_collect_is_deterministic_also_across_worker_processes(tmp_path):
    track = write_track(tmp_path, SHORT_TRACK_TOML, "short.toml")
    config = write_track(tmp_path, CONFIG, "cfg.toml")
    outs = []
    for name, workers in (("a", 1), ("b", 1), ("c", 2)):
        assert main(["collect", "--tracks", str(track), "--runs", "2", "--test-runs", "0", "--seed", "7",
                     "--config", str(config), "--workers", str(workers), "--out", str(tmp_path / name)]) == 0
        outs.append(tmp_path / name)
    a, b, c = (_logs(o) for o in outs)
    assert len(a) == 2 and a == b == c
    assert a["short_00.parquet"][0] != a["short_01.parquet"][0]   # the runs themselves differ
    manifests = [json.loads((o / "manifest.json").read_text()) for o in outs]
    assert manifests[0] == manifests[1] == manifests[2]


def test_train_is_deterministic(tmp_path, tiny_collection):
    def train(name: str, seed: int) -> tuple[bytes, dict]:
        out = tmp_path / name
        assert main(["train", str(tiny_collection), "--out", str(out), "--ensemble", "2", "--epochs", "3",
                     "--horizon", "0.2", "--seed", str(seed)]) == 0
        return (out / "weights.safetensors").read_bytes(), json.loads((out / "model.json").read_text())

    first, again, other = train("a", 5), train("b", 5), train("c", 6)
    assert first == again
    assert first[0] != other[0]


def test_compare_is_deterministic(tmp_path, tiny_model):
    track = write_track(tmp_path, SHORT_TRACK_TOML, "short.toml")
    outs = []
    for name in ("a", "b"):
        assert main(["compare", "--track", str(track), "--model", str(tiny_model), "--seed", "3", "--json",
                     "--out", str(tmp_path / name)]) == 0
        outs.append(tmp_path / name)
    a, b = (_logs(o) for o in outs)
    assert sorted(a) == sorted(f"{name}.parquet" for name in ("no_delay", "eps_no_dead_time", "baseline", "retuned_no_delay", "retuned", "learned", "model_based_dead_time", "model_based", "mpc_no_delay", "mpc", "mpc_learned"))
    assert a == b
    assert [json.loads((o / "compare.json").read_text()) for o in outs][0] == json.loads(
        (outs[1] / "compare.json").read_text())
    assert pq.read_table(outs[0] / "learned.parquet").column("compensation").to_numpy().any()
