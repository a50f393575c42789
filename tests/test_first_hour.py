"""A newcomer's first hour: actuator flags, the model's training actuator, scenario-stating outputs,
rounded JSON, effective config, one CLI convention, and every formerly silent wrong input as an error."""
import json
import shutil
import signal
import time

import numpy as np
import pytest

from simcar.cli import COMMANDS, _build_parser, main
from simcar.config import SimConfig, load_config
from simcar.output.json_format import rounded
from simcar.logs import read_log, read_meta
from simcar.render.hud import Hud, HudCar
from simcar.render.replay import track_of_log
from simcar.resources import default_model_dir
from subproc import start_simcar
from tiny import SHORT_TRACK_TOML


def run_cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "short.toml").write_text(SHORT_TRACK_TOML)
    return tmp_path


def one_line_error(rc, err, command, *fragments):
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"simcar {command}: error: ") and all(f in err for f in fragments), err


# --- the delay on the command line ---------------------------------------------------------------------

def test_actuator_flags_reach_the_run_config(work, capsys):
    rc, out, _ = run_cli(capsys, "drive", "--track", "short.toml", "--dead-time", "0.3", "--lag", "0.05",
                         "--rate-limit", "5", "--out", "run.parquet", "--json")
    assert rc == 0
    actuator = read_meta(work / "run.parquet")["config"]["actuator"]
    assert (actuator["dead_time_s"], actuator["lag_tau_s"], actuator["rate_limit_rad_s"]) == (0.3, 0.05, 5.0)
    sc = json.loads(out)["scenario"]
    assert (sc["dead_time_s"], sc["lag_tau_s"], sc["rate_limit_rad_s"]) == (0.3, 0.05, 5.0)


@pytest.mark.parametrize("command", ["drive", "compare", "collect"])
@pytest.mark.parametrize("flag,value,fragment", [("--dead-time", "1.5", "0 <= x <= 1"),
                                                 ("--dead-time", "-0.1", "0 <= x <= 1"),
                                                 ("--lag", "nan", "--lag nan"),
                                                 ("--rate-limit", "0", "0 < x <= 100")])
def test_actuator_flags_are_range_checked(work, capsys, command, flag, value, fragment):
    extra = ["--track", "short.toml"] if command == "drive" else []
    rc, _, err = run_cli(capsys, command, *extra, flag, value)
    one_line_error(rc, err, command, fragment)
    assert sorted(p.name for p in work.iterdir()) == ["short.toml"]


def test_no_delay_with_a_dead_time_is_refused(work, capsys):
    rc, _, err = run_cli(capsys, "drive", "--track", "short.toml", "--no-delay", "--dead-time", "0.3")
    one_line_error(rc, err, "drive", "--no-delay", "--dead-time")


# --- the model knows the actuator it was trained on ----------------------------------------------------

def test_training_records_the_actuator_and_tracker(tiny_model):
    trained_on = json.loads((tiny_model / "model.json").read_text())["trained_on"]
    assert trained_on == {"actuator": SimConfig().to_dict()["actuator"], "control": SimConfig().to_dict()["control"]}


def test_committed_models_record_the_default_config():
    for name in ("tdnn", "tdnn_paper"):
        meta = json.loads((default_model_dir().parent / name / "model.json").read_text())
        assert meta["trained_on"]["actuator"] == SimConfig().to_dict()["actuator"]


def test_model_on_another_dead_time_warns_once_and_strict_refuses(work, capsys):
    rc, out, err = run_cli(capsys, "drive", "--track", "short.toml", "--compensate", "--dead-time", "0.3")
    assert rc == 0
    warnings = [line for line in err.splitlines() if line.startswith("warning:")]
    assert warnings == ["warning: model models/tdnn was trained with [actuator] dead_time_s = 0.15, "
                        "this run uses 0.3; pass --strict to refuse"]
    rc, _, err = run_cli(capsys, "drive", "--track", "short.toml", "--compensate", "--dead-time", "0.3", "--strict")
    one_line_error(rc, err, "drive", "dead_time_s = 0.15, this run uses 0.3", "drop --strict")
    rc, _, err = run_cli(capsys, "drive", "--track", "short.toml", "--compensate")
    assert rc == 0 and "warning" not in err


def test_model_without_trained_on_warns(work, capsys, tiny_model):
    old = work / "old_model"
    shutil.copytree(tiny_model, old)
    meta = json.loads((old / "model.json").read_text())
    del meta["trained_on"]
    (old / "model.json").write_text(json.dumps(meta))
    rc, _, err = run_cli(capsys, "drive", "--track", "short.toml", "--compensate", "--model", old)
    assert rc == 0 and "does not record the actuator it was trained on" in err
    rc, _, err = run_cli(capsys, "compare", "--track", "short.toml", "--model", old, "--strict", "--out", "cmp")
    one_line_error(rc, err, "compare", "does not record the actuator")


# --- formerly silent wrong inputs -------------------------------------------------------------------------

def test_model_without_compensate_is_refused(work, capsys):
    rc, _, err = run_cli(capsys, "drive", "--track", "short.toml", "--model", default_model_dir())
    one_line_error(rc, err, "drive", "add --compensate")


@pytest.mark.parametrize("table,key", [("[track]", "speed_kph = 30"), ("[[segment]]", "grade_pct = 2")])
def test_track_toml_refuses_misspelt_keys(work, capsys, table, key):
    text = SHORT_TRACK_TOML.replace(f"{table}\n", f"{table}\n{key}\n", 1)
    (work / "typo.toml").write_text(text)
    rc, _, err = run_cli(capsys, "drive", "--track", "typo.toml")
    one_line_error(rc, err, "drive", "unknown key(s) " + key.split(" ")[0])


def test_paper_label_differs_from_the_default_model(work, capsys):
    labels = []
    for flag in ("--compensate", "--paper"):
        rc, out, _ = run_cli(capsys, "drive", "--track", "short.toml", flag, "--json")
        labels.append(json.loads(out)["label"])
    assert labels == ["delayed + learned compensator", "delayed + paper-faithful compensator"]


def test_compare_needs_force_to_replace_a_comparison(work, capsys):
    two = ("--runs", "baseline,no_delay")   # what --force guards does not depend on the rows
    assert run_cli(capsys, "compare", "--track", "short.toml", "--out", "cmp", "--seeds", "0", *two)[0] == 0
    before = (work / "cmp" / "compare.json").read_text()
    rc, _, err = run_cli(capsys, "compare", "--track", "short.toml", "--out", "cmp", "--seeds", "1", *two)
    one_line_error(rc, err, "compare", "--force")
    assert (work / "cmp" / "compare.json").read_text() == before
    assert run_cli(capsys, "compare", "--track", "short.toml", "--out", "cmp", "--seeds", "1", "--force", *two)[0] == 0


def test_compare_where_every_run_leaves_the_road_exits_1_without_percentages(work, capsys):
    rc, out, err = run_cli(capsys, "compare", "--track", "dlc", "--speed", "90", "--out", "cmp", "--seeds", "0",
                           "--json")
    doc = json.loads(out)["per_seed"]["0"]
    assert rc == 1 and "did not complete" in err
    assert doc["baseline"]["status"] != "completed"
    assert doc["learned"]["gap_closure_percent"]["max_abs_lateral_error"] is None
    assert doc["learned"]["change_percent"]["max_abs_lateral_error"] is None
    assert "| n/a |" in (work / "cmp" / "compare.md").read_text()


def test_sigterm_during_render_exits_143_and_leaves_no_temporary_file(work, capsys):
    assert run_cli(capsys, "drive", "--track", "short.toml", "--out", "run.parquet")[0] == 0
    proc = start_simcar("render", "run.parquet", "--out", "v.mp4", "--renderer", "tiny", "--size", "640x360",
                        cwd=work)
    deadline = time.monotonic() + 600   # a guard, not a timing
    while not list(work.glob(".v.*.tmp.mp4")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert list(work.glob(".v.*.tmp.mp4")), "the render never started writing"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and "terminated" in err
    assert sorted(p.name for p in work.iterdir()) == ["run.parquet", "short.toml"]


# --- outputs that say what ran ----------------------------------------------------------------------------

def test_json_is_rounded_and_drive_states_the_scenario(work, capsys):
    assert rounded({"a": 12.200000000000001, "b": [float("nan"), 1 / 3], "c": True}) == \
        {"a": 12.2, "b": [None, 0.333333], "c": True}
    rc, out, _ = run_cli(capsys, "drive", "--track", "short.toml", "--speed", "25", "--seed", "3",
                         "--compensate", "--json")
    doc = json.loads(out)
    sc = doc["scenario"]
    assert sc["track"] == "short" and sc["track_source"] == str(work / "short.toml")
    assert (sc["speed_kmh"], sc["dead_time_s"], sc["seed"]) == (25.0, SimConfig().actuator.dead_time_s, 3)
    assert sc["model"] == str(default_model_dir())
    assert all(len(repr(v).replace("-", "").replace(".", "").lstrip("0")) <= 8
               for v in doc.values() if isinstance(v, float))


def test_csv_track_speeds_are_stated_in_m_s(work, capsys):
    x = np.arange(0.0, 60.0, 1.0)
    (work / "line.csv").write_text("x,y,speed\n" + "".join(f"{v},0,8\n" for v in x))
    rc, out, _ = run_cli(capsys, "drive", "--track", "line.csv")
    assert rc == 0 and "(CSV speed column read in m/s)" in out and "up to 29 km/h" in out


def test_config_show_round_trips(work, capsys):
    rc, out, _ = run_cli(capsys, "config", "--show")
    assert rc == 0 and out.startswith("# simcar effective config")
    (work / "shown.toml").write_text(out)
    assert load_config(work / "shown.toml") == SimConfig()
    (work / "mine.toml").write_text("[actuator]\ndead_time_s = 0.3\n[compensator]\nkp = 0.6\n")
    rc, out, _ = run_cli(capsys, "config", "--show", "--config", "mine.toml")
    assert "dead_time_s = 0.3\n" in out
    (work / "shown.toml").write_text(out)
    assert load_config(work / "shown.toml") == load_config(work / "mine.toml")
    rc, _, err = run_cli(capsys, "config")
    one_line_error(rc, err, "config", "--show")


# --- logs that render anywhere ----------------------------------------------------------------------------

def test_custom_track_log_renders_from_another_folder(tmp_path, monkeypatch, capsys):
    here, elsewhere = tmp_path / "here", tmp_path / "elsewhere"
    here.mkdir(), elsewhere.mkdir()
    (here / "sbend.toml").write_text(SHORT_TRACK_TOML)
    monkeypatch.chdir(here)
    assert run_cli(capsys, "drive", "--track", "sbend.toml", "--out", "run.parquet")[0] == 0
    meta = read_meta(here / "run.parquet")
    assert meta["track_source"] == str(here / "sbend.toml") and meta["track_file_text"] == SHORT_TRACK_TOML
    (here / "sbend.toml").unlink()   # the track file is gone: the log's copy of it is enough
    monkeypatch.chdir(elsewhere)
    log = read_log(here / "run.parquet")
    assert track_of_log(log, {}).fingerprint == meta["track_fingerprint"]
    rc, out, _ = run_cli(capsys, "render", here / "run.parquet", "-o", "v.mp4", "--renderer", "tiny",
                         "--size", "160x90", "--fps", "2")
    assert rc == 0 and (elsewhere / "v.mp4").stat().st_size > 1000
    (elsewhere / "other.toml").write_text(SHORT_TRACK_TOML.replace("angle_deg = 45.0", "angle_deg = 30.0"))
    rc, _, err = run_cli(capsys, "render", here / "run.parquet", "--out", "w.mp4", "--track", "other.toml")
    one_line_error(rc, err, "render", "is not the track")


# --- one CLI convention -----------------------------------------------------------------------------------

def test_every_help_shows_an_example_exit_codes_and_defaults():
    commands = _build_parser().commands
    assert list(COMMANDS) == list(commands)
    for name, p in commands.items():
        text = p.format_help()
        assert "exit codes: 0 done; 1 a run did not complete" in text and "130" in text and "143" in text, name
        assert f"example:\n  simcar {name}" in text, name
    render = " ".join(commands["render"].format_help().split())
    assert "{side-by-side,overlay}" in render and "{chase,top,orbit}" in render and "(default 1280x720)" in render
    assert "-o OUT, --out OUT" in render or "-o FILE.mp4, --out FILE.mp4" in render
    sweep = " ".join(commands["sweep"].format_help().split())
    assert "(default 20 30 40)" in sweep and "(default dlc iso_lane_change slalom crest_road)" in sweep


def test_unknown_flag_points_to_the_sub_command_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["drive", "--track", "dlc", "--bogus"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "unrecognized arguments: --bogus; see `simcar drive --help`" in err


# --- video at small sizes --------------------------------------------------------------------------------

def test_small_panel_hud_covers_a_corner_only():
    car = HudCar("delayed + learned compensator", (61, 139, 255), 8.3, 0.5, 0.45, 0.123, "")
    for (w, h), limit in (((320, 180), 0.12), ((1280, 720), 0.12)):
        panel = np.full((h, w, 3), 255, np.uint8)
        Hud(h).draw(panel, 12.3, [car])
        covered = np.mean(np.any(panel != 255, axis=2))
        assert covered < limit, (w, h, covered)
