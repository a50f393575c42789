"""`simcar collect` and `simcar drive` from the command line: outputs, metrics, and every bad input
giving one line on stderr, exit status 2, no traceback and nothing written."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from simcar.cli import main
from simcar.logs import read_log, read_meta

JSON_KEYS = {"max_abs_lateral_error", "rms_lateral_error", "steering_oscillation", "duration", "status"}


def run_cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def assert_one_line_error(rc, out, err, command):
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"simcar {command}: error: ")
    assert "Traceback" not in err and out == ""


@pytest.fixture
def work(tmp_path, monkeypatch):
    """An empty working folder as cwd, holding the bad input files."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


# ---------------------------------------------------------------- collect

def test_collect_tiny_writes_a_log_and_a_manifest(work, capsys):
    rc, out, _ = run_cli(capsys, "collect", "--tracks", "rfs_straight", "--runs", "1", "--test-runs", "0", "--out", work / "c")
    assert rc == 0
    assert "collected 1 runs" in out
    assert sorted(p.name for p in (work / "c").iterdir()) == ["manifest.json", "rfs_straight_00.parquet"]
    manifest = json.loads((work / "c" / "manifest.json").read_text())
    assert manifest["tracks"] == ["rfs_straight"] and manifest["runs_per_track"] == 1
    (entry,) = manifest["runs"]
    assert entry["file"] == "rfs_straight_00.parquet" and entry["status"] == "completed"
    log = read_log(work / "c" / entry["file"])
    assert len(log) == entry["rows"] == manifest["total_rows"]
    assert log.meta["track"] == "rfs_straight" and log.meta["seed"] == entry["seed"]

    # a second call refuses to overwrite; --resume keeps the run; --force starts anew
    before = (work / "c" / entry["file"]).stat().st_mtime_ns
    assert_one_line_error(*run_cli(capsys, "collect", "--tracks", "rfs_straight", "--runs", "1", "--test-runs", "0",
                                   "--out", work / "c"), "collect")
    rc, out, _ = run_cli(capsys, "collect", "--tracks", "rfs_straight", "--runs", "1", "--test-runs", "0", "--out", work / "c",
                         "--resume")
    assert rc == 0 and (work / "c" / entry["file"]).stat().st_mtime_ns == before


def test_collect_with_two_workers_writes_the_same_logs_as_one(work, capsys):
    args = ["collect", "--tracks", "rfs_straight", "--runs", "2", "--test-runs", "0", "--seed", "5"]
    assert run_cli(capsys, *args, "--out", work / "one")[0] == 0
    assert run_cli(capsys, *args, "--out", work / "two", "--workers", "2")[0] == 0
    one = json.loads((work / "one" / "manifest.json").read_text())["runs"]
    two = json.loads((work / "two" / "manifest.json").read_text())["runs"]
    assert len(one) == 2
    assert one == two   # same files, seeds, rows and sha256, in plan order


@pytest.mark.parametrize("case", ["unknown_track", "malformed_track", "malformed_config", "negative_delay",
                                  "bad_period", "zero_runs", "zero_workers", "out_is_a_file", "unwritable_out"])
def test_collect_bad_input(work, capsys, case):
    (work / "bad.toml").write_text("[track\n")
    (work / "neg.toml").write_text("[actuator]\ndead_time_s = -0.2\n")
    (work / "period.toml").write_text("[control]\nphysics_hz = 250.0\n")
    (work / "afile").write_text("")
    args = {"unknown_track": ["--tracks", "moon"],
            "malformed_track": ["--tracks", "bad.toml"],
            "malformed_config": ["--config", "bad.toml"],
            "negative_delay": ["--config", "neg.toml"],
            "bad_period": ["--config", "period.toml"],
            "zero_runs": ["--runs", "0"],
            "zero_workers": ["--workers", "0"],
            "out_is_a_file": ["--out", "afile"],
            "unwritable_out": ["--out", "/proc/simcar-collect"]}[case]
    if "--out" not in args:
        args += ["--out", "c"]
    before = tree(work)
    assert_one_line_error(*run_cli(capsys, "collect", "--tracks", "rfs_straight", *args), "collect")
    assert tree(work) == before
    assert not Path("/proc/simcar-collect").exists()


# ---------------------------------------------------------------- drive

@pytest.fixture(scope="module")
def dlc_metrics(tmp_path_factory):
    """`drive --track dlc --json` with and without --no-delay (one run each for the module)."""
    results = {}
    for name, extra in (("delayed", []), ("ideal", ["--no-delay"])):
        out = tmp_path_factory.mktemp(name) / "dlc.parquet"
        proc_rc = main(["drive", "--track", "dlc", "--json", "--out", str(out), *extra])
        results[name] = (proc_rc, out)
    return results


def test_drive_dlc_json_with_and_without_delay(dlc_metrics):
    metrics = {}
    for name, (rc, out) in dlc_metrics.items():
        assert rc == 0
        meta = read_meta(out)
        assert meta["status"] == "completed" and meta["track"] == "dlc"
        assert meta["config"]["actuator"]["ideal"] is (name == "ideal")
        metrics[name] = meta["metrics"]
    for m in metrics.values():
        assert JSON_KEYS <= set(m)
        assert m["duration"] == pytest.approx(24.0, abs=1.0)   # 200 m at 30 km/h
    # the paper's premise: delay hurts tracking and steadiness
    assert metrics["delayed"]["max_abs_lateral_error"] > 1.5 * metrics["ideal"]["max_abs_lateral_error"]
    assert metrics["delayed"]["rms_lateral_error"] > metrics["ideal"]["rms_lateral_error"]
    assert metrics["delayed"]["steering_oscillation"] > metrics["ideal"]["steering_oscillation"]


def test_drive_json_prints_one_object_with_the_keys(work, capsys):
    rc, out, _ = run_cli(capsys, "drive", "--track", "dlc", "--no-delay", "--json")
    assert rc == 0
    m = json.loads(out)
    assert JSON_KEYS <= set(m)
    assert m["status"] == "completed"
    assert 0 < m["rms_lateral_error"] <= m["max_abs_lateral_error"] < 0.5
    assert tree(work) == []   # nothing written without --out


def test_drive_text_output(work, capsys):
    rc, out, _ = run_cli(capsys, "drive", "--track", "rfs_straight", "--speed", "20")
    assert rc == 0
    scenario, result = out.splitlines()
    assert scenario.startswith("scenario: track rfs_straight (") and "speed 20 km/h, dead time 0.15 s" in scenario
    assert "seed 0, no compensator; errors in m" in scenario
    assert result.startswith("rfs_straight (delayed): max |lateral error|")
    assert "RMS lateral error" in result and "steering oscillation" in result and "completed" in result


def test_drive_that_leaves_the_road_keeps_its_log(work, capsys):
    rc, out, _ = run_cli(capsys, "drive", "--track", "rfs_uturn", "--speed", "57.6", "--json",
                         "--out", "off.parquet")
    assert rc == 1
    assert json.loads(out)["status"] == "off_road"
    log = read_log(work / "off.parquet")
    assert log.meta["status"] == "off_road"
    assert log.meta["metrics"]["status"] == "off_road"
    assert abs(log["true_lateral_error"][-1]) > 3.0   # the end condition reads the truth


def test_drive_force_overwrites(work, capsys):
    (work / "x.parquet").write_text("old")
    rc, _, _ = run_cli(capsys, "drive", "--track", "rfs_straight", "--speed", "40", "--out", "x.parquet",
                       "--force", "--no-delay")
    assert rc == 0
    assert read_meta(work / "x.parquet")["track"] == "rfs_straight"


BAD_DRIVE = {
    "unknown_track": ["--track", "moon"],
    "missing_track_file": ["--track", "nope.toml"],
    "malformed_track_toml": ["--track", "bad.toml"],
    "malformed_track_csv": ["--track", "bad.csv"],
    "malformed_config": ["--track", "dlc", "--config", "bad.toml"],
    "unknown_config_key": ["--track", "dlc", "--config", "unknown.toml"],
    "missing_config": ["--track", "dlc", "--config", "nope.toml"],
    "negative_delay": ["--track", "dlc", "--config", "neg.toml"],
    "bad_period": ["--track", "dlc", "--config", "period.toml"],
    "zero_speed_profile": ["--track", "zero.csv"],
    "zero_speed_toml": ["--track", "zero.toml"],
    "zero_speed_flag": ["--track", "dlc", "--speed", "0"],
    "nan_speed_flag": ["--track", "dlc", "--speed", "nan"],
    "unwritable_out_proc": ["--track", "dlc", "--out", "/proc/simcar-test.parquet"],
    "unwritable_out_under_a_file": ["--track", "dlc", "--out", "afile/x.parquet"],
    "out_is_a_directory": ["--track", "dlc", "--out", "adir"],
    "out_wrong_suffix": ["--track", "dlc", "--out", "x.txt"],
    "out_exists": ["--track", "dlc", "--out", "exists.parquet"],
}


def _bad_inputs(folder: Path) -> None:
    (folder / "bad.toml").write_text("[track\nname = 'x'\n")
    (folder / "bad.csv").write_text("x,y,speed\n0,0,5\n0,0,5\n10,0,5\n")
    (folder / "unknown.toml").write_text("[actuator]\ndeadtime = 0.2\n")
    (folder / "neg.toml").write_text("[actuator]\ndead_time_s = -0.1\n")
    (folder / "period.toml").write_text("[control]\ncontrol_period_s = 0.05\nphysics_hz = 250.0\n")
    (folder / "zero.csv").write_text("x,y,z,speed\n0,0,0,0\n10,0,0,0\n20,0,0,0\n")
    (folder / "zero.toml").write_text("[track]\nspeed_kmh = 0\n[[segment]]\nkind = 'straight'\nlength_m = 50.0\n")
    (folder / "afile").write_text("")
    (folder / "adir").mkdir()
    (folder / "exists.parquet").write_text("keep me")


@pytest.mark.parametrize("case", sorted(BAD_DRIVE))
def test_drive_bad_input(work, capsys, case):
    _bad_inputs(work)
    before = {p: p.stat().st_mtime_ns for p in work.rglob("*")}
    assert_one_line_error(*run_cli(capsys, "drive", *BAD_DRIVE[case]), "drive")
    assert {p: p.stat().st_mtime_ns for p in work.rglob("*")} == before
    assert (work / "exists.parquet").read_text() == "keep me"
    assert not Path("/proc/simcar-test.parquet").exists()


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root may write a read-only folder")
def test_drive_into_a_read_only_folder(work, capsys):
    ro = work / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert_one_line_error(*run_cli(capsys, "drive", "--track", "dlc", "--out", ro / "x.parquet"), "drive")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("argv", [["drive", "--track", "moon"],
                                  ["drive", "--track", "dlc", "--config", "neg.toml"]])
def test_bad_input_from_a_real_process(work, argv):
    _bad_inputs(work)
    proc = subprocess.run([sys.executable, "-m", "simcar", *argv], capture_output=True, text=True, timeout=120,
                          cwd=work)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("simcar drive: error: "), proc.stderr


def test_help_shows_the_configs_defaults_and_every_builtin_track(capsys):
    """Help text is generated from ActuatorParams and the track folder, so it cannot drift from them."""
    from simcar.config import ActuatorParams
    from simcar.plant.tracks import builtin_names
    for command in ("drive", "compare", "collect"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert f"dead_time_s, {ActuatorParams().dead_time_s:g})" in text
    with pytest.raises(SystemExit):
        main(["drive", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert all(name in text for name in builtin_names())


def test_scenario_line_names_a_plugin_compensator_and_the_tracker():
    from simcar.config import SimConfig
    from simcar.experiments.run_options import scenario, scenario_line
    from simcar.plant.tracks import load_track
    cfg = SimConfig().replace("control", tracker="mpc")
    sc = scenario(load_track("dlc"), cfg, None, None, "lead (plug-in)")
    line = scenario_line(sc)
    assert sc["compensator"] == "lead (plug-in)" and "compensator lead (plug-in)" in line and "tracker mpc" in line
    assert "no compensator" in scenario_line(scenario(load_track("dlc"), SimConfig(), None))
