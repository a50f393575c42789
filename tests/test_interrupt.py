"""Ctrl-C (SIGINT) during long commands: exit 130, a message saying what was kept, finished outputs
intact and valid, no partial or temporary file left; `collect --resume` finishes the job."""
import hashlib
import importlib.util
import json
import shutil
import signal
import threading
import time
from pathlib import Path

import pytest

from simcar.learn.nn.artifact import load_artifact
from subproc import interrupt, run_simcar, start_simcar
from tiny import SHORT_TRACK_TOML, write_track

RUNS = 8


def _wait_for(condition, proc, timeout_s=60.0):
    """Poll until `condition()` holds; fail if the child exits or time runs out first."""
    end = time.monotonic() + timeout_s
    while not condition():
        assert proc.poll() is None, f"finished before it could be interrupted: {proc.communicate()}"
        assert time.monotonic() < end, "timed out waiting for the child"
        time.sleep(0.03)


def _manifest_runs(folder: Path) -> list[dict]:
    try:
        return json.loads((folder / "manifest.json").read_text())["runs"]
    except (FileNotFoundError, json.JSONDecodeError, KeyError):
        return []


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if ".tmp" in p.name)


class _StderrLines:
    """Collect a child's stderr in the background (tqdm writes progress there)."""

    def __init__(self, proc):
        self.text = ""
        self._thread = threading.Thread(target=self._pump, args=(proc,), daemon=True)
        self._thread.start()

    def _pump(self, proc):
        for chunk in iter(lambda: proc.stderr.read(1), ""):
            self.text += chunk

    def rest(self, proc, timeout_s=60.0) -> str:
        proc.wait(timeout=timeout_s)
        self._thread.join(timeout=5)
        return self.text


@pytest.mark.parametrize("workers, group", [(1, False), (2, True)], ids=["workers 1", "workers 2, Ctrl-C to the group"])
def test_collect_keeps_finished_runs_and_resume_completes(tmp_path, workers, group):
    write_track(tmp_path, SHORT_TRACK_TOML, "short.toml")
    args = ["collect", "--tracks", "short.toml", "--runs", RUNS, "--test-runs", "0", "--out", "c", "--workers", workers]
    proc = start_simcar(*args, cwd=tmp_path)
    out = tmp_path / "c"
    _wait_for(lambda: len(_manifest_runs(out)) >= 1, proc)
    rc, _, err = interrupt(proc, group=group)

    assert rc == 130, err
    assert "Traceback" not in err
    kept = _manifest_runs(out)
    assert 1 <= len(kept) < RUNS
    assert f"kept {len(kept)} complete run(s)" in err and "--resume" in err
    assert _leftovers(out) == []
    for entry in kept:   # every listed run is complete and is what the manifest says
        assert entry["status"] == "completed" and _sha256(out / entry["file"]) == entry["sha256"]
    before = {e["file"]: (out / e["file"]).stat().st_mtime_ns for e in kept}

    done = run_simcar(*args, "--resume", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    final = _manifest_runs(out)
    assert len(final) == RUNS and _leftovers(out) == []
    assert sorted(p.name for p in out.glob("*.parquet")) == sorted(e["file"] for e in final)
    assert all(_sha256(out / e["file"]) == e["sha256"] for e in final)
    assert all((out / f).stat().st_mtime_ns == t for f, t in before.items()), "resume redid a finished run"


def test_train_interrupted_keeps_the_old_model_and_creates_no_new_one(tmp_path, tiny_collection, tiny_model):
    """Two children at once: one retraining over an existing model (--force), one into a new folder."""
    old, fresh = tmp_path / "old", tmp_path / "fresh"
    shutil.copytree(tiny_model, old)
    files = {p.name: p.read_bytes() for p in old.iterdir()}
    slow = ["--ensemble", "10", "--epochs", "1000"]
    procs = [start_simcar("train", tiny_collection, "--out", out, *extra, *slow, cwd=tmp_path)
             for out, extra in ((old, ["--force"]), (fresh, []))]
    errs = [_StderrLines(p) for p in procs]
    for proc, err in zip(procs, errs):
        _wait_for(lambda: "train tdnn" in err.text, proc, timeout_s=90)
    for proc in procs:
        proc.send_signal(signal.SIGINT)
    texts = [err.rest(proc) for proc, err in zip(procs, errs)]

    assert [p.returncode for p in procs] == [130, 130], texts
    assert not any("Traceback" in t for t in texts)
    assert f"{old} is unchanged" in texts[0] and f"{fresh} was not created" in texts[1]
    assert {p.name: p.read_bytes() for p in old.iterdir()} == files
    load_artifact(old)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old"]


def test_render_interrupted_leaves_no_partial_video(tmp_path, tiny_collection):
    if importlib.util.find_spec("simcar.render.replay") is None:
        pytest.skip("simcar render is not available yet")
    log = tiny_collection / "rfs_uturn_00.parquet"
    proc = start_simcar("render", log, "-o", "v.mp4", "--size", "320x180", cwd=tmp_path)
    _wait_for(lambda: any(tmp_path.iterdir()), proc, timeout_s=90)   # the encoder's temporary file
    time.sleep(0.3)
    rc, _, err = interrupt(proc)
    assert rc == 130, err
    assert "Traceback" not in err and "interrupted" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_sweep_interrupted_keeps_only_finished_files(tmp_path):
    if importlib.util.find_spec("simcar.experiments.sweep.run") is None:
        pytest.skip("simcar sweep is not available yet (the lead is writing it)")
    proc = start_simcar("sweep", "--dead-times", "0.1", "0.2", "--speeds", "20", "--seeds", "1", "--tracks", "dlc",
                        "--workers", "1", "--sensors", "ideal", "--out", "sw", cwd=tmp_path)
    _wait_for(lambda: (tmp_path / "sw").exists() and any((tmp_path / "sw").rglob("*.parquet")), proc, 300)
    rc, _, err = interrupt(proc)
    assert rc == 130, err
    assert "Traceback" not in err and "interrupted" in err
    assert _leftovers(tmp_path) == []
    for path in (tmp_path / "sw").rglob("*.json"):
        json.loads(path.read_text())


def test_demo_interrupted_in_its_pool_is_quiet_and_leaves_no_hidden_folder(tmp_path):
    proc = start_simcar("demo", "--fast", "--no-video", "--out", "d", cwd=tmp_path)
    work = tmp_path / ".d.incomplete"
    _wait_for(lambda: len(_manifest_runs(work / "collect")) >= 1, proc, timeout_s=120)
    rc, _, err = interrupt(proc, group=True)   # as a terminal's Ctrl-C: the pool's workers get it too
    assert rc == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert not work.exists() and not (tmp_path / "d").exists()
