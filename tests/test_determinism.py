"""Same seed and config, same outputs: `collect` (also with --workers 2), `train` and `compare`.

Logs are compared by a hash of their data columns and by their metadata, models by their weights
and model.json.
"""
import hashlib
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from simcar.experiments.compare import RUNS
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


def test_compare_is_deterministic_on_one_or_two_workers(tmp_path, tiny_model):
    track = write_track(tmp_path, SHORT_TRACK_TOML, "short.toml")
    outs = []
    for name, workers in (("a", "1"), ("b", "2")):
        assert main(["compare", "--track", str(track), "--model", str(tiny_model), "--seeds", "4", "--json",
                     "--workers", workers, "--out", str(tmp_path / name)]) == 0
        outs.append(tmp_path / name)
    a, b = (_logs(o) for o in outs)
    assert sorted(a) == sorted(f"{name}.parquet" for name in RUNS)
    assert a == b
    assert _logs(outs[0] / "seeds" / "4") == _logs(outs[1] / "seeds" / "4")
    assert [json.loads((o / "compare.json").read_text()) for o in outs][0] == json.loads(
        (outs[1] / "compare.json").read_text())
    assert pq.read_table(outs[0] / "learned.parquet").column("compensation").to_numpy().any()


EMULATED_CPU = "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"
"""NumPy's dispatch levels above the x86-64-v2 baseline: with these disabled NumPy runs the kernels an
older CPU (or one without AVX-512, whose SVML transcendental functions differ) would run."""


def test_collection_is_bit_identical_under_another_cpus_numpy_kernels(tmp_path):
    """The contract across x86-64 CPUs: uncompensated runs on a curved built-in road (its geometry and
    road mesh through `simcar.plant.portable_math`) do not depend on which SIMD kernels NumPy picks."""
    import subprocess
    from subproc import child_env, simcar_cmd
    args = ["collect", "--tracks", "rfs_esses", "dlc", "--runs", "1", "--test-runs", "0", "--seed", "3"]
    assert main([*args, "--out", str(tmp_path / "here")]) == 0
    env = dict(child_env(), NPY_DISABLE_CPU_FEATURES=EMULATED_CPU)
    proc = subprocess.run(simcar_cmd(*args, "--out", tmp_path / "other"), env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    here, other = _logs(tmp_path / "here"), _logs(tmp_path / "other")
    assert sorted(here) == sorted(other) and len(here) == 2
    assert {k: v[0] for k, v in here.items()} == {k: v[0] for k, v in other.items()}
