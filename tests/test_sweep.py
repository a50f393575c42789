"""`simcar sweep` on the local backend: grid validation, shared work, per-cell results, failures, resume."""
import os
import signal
import subprocess
import time

import pytest

from simcar.errors import SimcarError
from simcar.experiments.sweep import run as sweep_mod
from simcar.experiments.sweep.run import CELLS_FILE, sweep
from simcar.experiments.sweep.grid import load_grid_file, make_grid, plan
from subproc import child_env, run_simcar, simcar_cmd
from sweep_tiny import grid_toml, reuse_plants, tiny_grid, tiny_grid_values, SWEEP_CFG


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("sweep")


@pytest.fixture(scope="module")
def reference(folder):
    """The tiny grid, run in this process (1 worker): the numbers every other run must give."""
    out = folder / "ref"
    result = sweep(out, tiny_grid(folder), SWEEP_CFG, workers=1, progress=False)
    return out, result


def test_grid_file_keys_are_checked(tmp_path):
    bad = tmp_path / "g.toml"
    for text, words in (("[sweep]\nactuator.dead_tme_s = [0.1]", "known [actuator] keys: model, dead_time_s"),
                        ("[sweep]\nrun.seed = [1, 2]", "unknown or fixed key 'run.seed'"),
                        ("[sweep]\nwheels.x = [1]", "unknown key 'wheels'"),
                        ("[sweep]\nvehicle.mass_kg = 1500.0", "must be a non-empty list")):
        bad.write_text(text)
        with pytest.raises(SimcarError, match=words.replace("[", r"\[").replace("]", r"\]")):
            load_grid_file(bad)
    with pytest.raises(SimcarError, match="must be a number"):
        make_grid({"axes": {"vehicle.mass_kg": ["heavy"]}}, SWEEP_CFG)
    with pytest.raises(SimcarError, match="dead time 2"):
        make_grid({"axes": {"actuator.dead_time_s": [2]}}, SWEEP_CFG)
    with pytest.raises(SimcarError, match="seeds"):
        make_grid({"seeds": 0}, SWEEP_CFG)


def test_cells_that_share_a_plant_share_its_collection_and_model():
    grid = make_grid({"tracks": ["dlc"], "speeds_kmh": [20.0, 30.0], "seeds": 2,
                      "axes": {"actuator.dead_time_s": [0.1, 0.2], "compensator.ki": [0.3, 0.5],
                               "vehicle.cornering_stiffness_front_n_rad": [1.0e5]}}, SWEEP_CFG)
    p = plan(grid, SWEEP_CFG)
    assert (len(p.cells), len(p.collections), len(p.gain_searches)) == (16, 2, 4)
    assert len({c["key"] for c in p.cells}) == 16
    assert [c["key"] for c in plan(grid, SWEEP_CFG).cells] == [c["key"] for c in p.cells]
    # the cells on three everyday plants: three times the cells, the same collections and gain searches
    world = make_grid({"tracks": ["dlc"], "speeds_kmh": [20.0, 30.0], "seeds": 2, "world": "everyday", "plants": 3,
                       "axes": dict(grid.axes)}, SWEEP_CFG)
    w = plan(world, SWEEP_CFG)
    assert (len(w.cells), len(w.collections), len(w.gain_searches)) == (48, 2, 4)
    assert len({c["key"] for c in w.cells}) == 48 and {c["plant"] for c in w.cells} == {0, 1, 2}
    assert all(c["world"] == "everyday" for c in w.cells) and set(w.collections) == set(p.collections)
    with pytest.raises(SimcarError, match='"nominal" world is one car'):
        make_grid({"plants": 3}, SWEEP_CFG)
    with pytest.raises(SimcarError, match="plants = 0"):
        make_grid({"world": "everyday", "plants": 0}, SWEEP_CFG)


def test_two_workers_give_the_same_sweep_json_and_a_table_per_parameter(folder, reference):
    ref_out, ref = reference
    assert len(ref["cells"]) == 3 and ref["failed_cells"] == 0 and not ref["partial"]
    assert len((ref_out / CELLS_FILE).read_text().splitlines()) == 3
    out = folder / "two"
    reuse_plants(ref_out, out)
    sweep(out, tiny_grid(folder), SWEEP_CFG, workers=2, progress=False)
    assert (out / "sweep.json").read_text() == (ref_out / "sweep.json").read_text()
    md = (out / "sweep.md").read_text()
    assert "**actuator.dead_time_s**" in md and "| 0.2 | 3 |" in md
    with pytest.raises(SimcarError, match="--resume"):
        sweep(out, tiny_grid(folder), SWEEP_CFG, workers=1, progress=False)


def test_a_failed_cell_is_recorded_and_the_others_finish(folder, reference, monkeypatch):
    ref_out, ref = reference
    real = sweep_mod.run_comparison

    def flaky(track, cfg, *args, **kwargs):
        if cfg.run.seed == 1:
            raise RuntimeError("injected failure")
        return real(track, cfg, *args, **kwargs)

    monkeypatch.setattr(sweep_mod, "run_comparison", flaky)
    out = folder / "flaky"
    reuse_plants(ref_out, out)
    result = sweep(out, tiny_grid(folder), SWEEP_CFG, workers=1, progress=False)
    assert result["failed_cells"] == 1
    failed = [c for c in result["cells"] if "error" in c]
    assert failed[0]["seed"] == 1 and "injected failure" in failed[0]["error"]
    assert [c for c in result["cells"] if "error" not in c] == [c for c in ref["cells"] if c["seed"] != 1]
    monkeypatch.setattr(sweep_mod, "run_comparison", real)
    resumed = sweep(out, tiny_grid(folder), SWEEP_CFG, workers=1, resume=True, progress=False)
    assert resumed["cells"] == ref["cells"]   # --resume retries the failed cell only


def test_killed_sweep_resumes_without_recomputing_finished_cells(folder, reference):
    ref_out, _ = reference
    out = folder / "killed"
    reuse_plants(ref_out, out)
    grid = grid_toml(folder)
    proc = subprocess.Popen(simcar_cmd("sweep", "--grid", grid, "--workers", "1", "--sensors", "ideal", "--out", out), env=child_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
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
    res = run_simcar("sweep", "--grid", grid, "--workers", "1", "--sensors", "ideal", "--out", out, "--resume", cwd=folder)
    assert res.returncode == 0, res.stderr
    assert f"({len(before)} already finished)" in res.stderr
    after = jsonl.read_text().splitlines()
    assert after[:len(before)] == before and len(after) == 3   # only the missing cells were computed
    assert (out / "sweep.json").read_text() == (ref_out / "sweep.json").read_text()


def test_cells_on_drawn_plants_keep_the_cars_model_and_differ(folder, reference):
    ref_out, ref = reference
    out = folder / "world"
    reuse_plants(ref_out, out)   # the same collection and model: the cells' plants never change what was trained
    values = dict(tiny_grid_values(folder, seeds=1), world="everyday", plants=2)
    result = sweep(out, make_grid(values, SWEEP_CFG), SWEEP_CFG, workers=1, progress=False)
    cells = result["cells"]
    assert [c["plant"] for c in cells] == [0, 1] and result["failed_cells"] == 0
    assert {c["model"] for c in cells} == {ref["cells"][0]["model"]} and cells[0]["gains"] == ref["cells"][0]["gains"]
    errors = [c["summary"]["baseline"]["max_abs_lateral_error"] for c in cells]
    assert errors[0] != errors[1] and ref["cells"][0]["summary"]["baseline"]["max_abs_lateral_error"] not in errors
    assert "x 2 everyday plants" in (out / "sweep.md").read_text()


def test_ray_backend_without_ray_says_what_to_install(monkeypatch):
    import sys

    from simcar.runtime.backends import make_backend
    monkeypatch.setitem(sys.modules, "ray", None)   # import ray now fails as if it were not installed
    with pytest.raises(SimcarError, match=r"needs the 'ray' extra: pip install 'simcar\[ray\]'"):
        make_backend("ray", 2)
    with pytest.raises(SimcarError, match="--address needs --backend ray"):
        make_backend("local", 2, "127.0.0.1:6379")
    from simcar.runtime.pools import max_workers
    with pytest.raises(SimcarError, match=f"--workers {max_workers() + 1} must be between 1 and {max_workers()}"):
        make_backend("local", max_workers() + 1)
