"""`simcar sweep --backend ray` on one local Ray instance (2 CPUs, started once): the same sweep.json as the
local pool, a worker killed mid-sweep, a driver killed mid-sweep and resumed through --address."""
import os
import signal
import subprocess
import time

import pytest

ray = pytest.importorskip("ray", reason="the Ray backend needs the 'ray' extra: pip install 'simcar[ray]'")

from simcar.experiments.sweep.run import CELLS_FILE, CRASH_ENV, sweep  # noqa: E402
from subproc import child_env, run_simcar, simcar_cmd  # noqa: E402
from sweep_tiny import SWEEP_CFG, grid_toml, reuse_plants, tiny_grid  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    """A local Ray instance with 2 CPUs; returns its address (for child processes to join)."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": path, "MPLBACKEND": "Agg"}})
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("sweep_ray")


@pytest.fixture(scope="module")
def reference(folder):
    out = folder / "local"
    sweep(out, tiny_grid(folder), SWEEP_CFG, workers=2, progress=False)
    return out


def test_ray_gives_the_same_sweep_json_as_the_local_pool(cluster, folder, reference):
    out = folder / "ray"
    sweep(out, tiny_grid(folder), SWEEP_CFG, backend="ray", workers=2, progress=False)
    assert (out / "sweep.json").read_text() == (reference / "sweep.json").read_text()


def test_a_killed_ray_worker_loses_no_cell(cluster, folder, reference, monkeypatch):
    out = folder / "ray_crash"
    reuse_plants(reference, out)
    marker = folder / "crashed_once"
    monkeypatch.setenv(CRASH_ENV, str(marker))
    result = sweep(out, tiny_grid(folder), SWEEP_CFG, backend="ray", workers=2, progress=False)
    assert marker.exists(), "no worker was killed"
    assert result["failed_cells"] == 0
    assert (out / "sweep.json").read_text() == (reference / "sweep.json").read_text()


def test_a_killed_ray_driver_resumes_without_recomputing(cluster, folder, reference):
    out = folder / "ray_killed"
    reuse_plants(reference, out)
    grid = grid_toml(folder)
    args = ("sweep", "--grid", grid, "--backend", "ray", "--address", cluster, "--sensors", "ideal", "--out", out)
    proc = subprocess.Popen(simcar_cmd(*args), env=child_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    jsonl = out / CELLS_FILE
    deadline = time.monotonic() + 600   # a guard, not a timing: the first cell may take long on a loaded machine
    while proc.poll() is None and time.monotonic() < deadline:
        if jsonl.exists() and jsonl.read_text().count("\n") >= 1:
            os.killpg(proc.pid, signal.SIGKILL)
            break
        time.sleep(0.02)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, "the sweep finished before it could be killed"
    before = jsonl.read_text().splitlines()
    assert 1 <= len(before) < 3
    res = run_simcar(*args, "--resume", cwd=folder)
    assert res.returncode == 0, res.stderr
    assert f"({len(before)} already finished)" in res.stderr
    after = jsonl.read_text().splitlines()
    assert after[:len(before)] == before and len(after) == 3
    assert (out / "sweep.json").read_text() == (reference / "sweep.json").read_text()
