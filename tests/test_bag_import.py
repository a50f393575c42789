"""`simcar import`: bags of each kind written from a simulated log come back as the same log."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags", reason="the importer needs the 'bags' extra (rosbags)")

from bagtools import CLOCK0_S, write_bag  # noqa: E402

from simcar.cli import main as cli_main  # noqa: E402
from simcar.errors import SimcarError  # noqa: E402
from simcar.integrations.bag_import import import_bag  # noqa: E402
from simcar.integrations.bag_read import parse_topic_map  # noqa: E402
from simcar.learn.analysis import analyze  # noqa: E402
from simcar.logs import read_log  # noqa: E402

KINDS = ("rosbag1", "rosbag2", "mcap")
JITTER_S = 0.002
COMPARED = ("steering_wheel_angle", "steering_wheel_angle_cmd", "steering_wheel_torque", "speed",
            "wheel_speed_fl", "wheel_speed_rr", "vx", "vy", "wx", "wz", "ax", "ay", "az", "x", "y", "qz", "qw",
            "yaw_rate_des", "v_des")


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    """A 34 s delayed run on rfs_uturn (default config, seed 0)."""
    path = tmp_path_factory.mktemp("sim") / "uturn.parquet"
    assert cli_main(["drive", "--track", "rfs_uturn", "--out", str(path)]) == 0
    return read_log(path)


def _bag_path(tmp: Path, kind: str, name: str = "drive") -> Path:
    return tmp / (f"{name}.bag" if kind == "rosbag1" else name)


@pytest.fixture(scope="module")
def imported(sim_log, tmp_path_factory):
    """kind -> (import result, imported log)."""
    out = {}
    for kind in KINDS:
        tmp = tmp_path_factory.mktemp(kind)
        bag = write_bag(sim_log.columns, _bag_path(tmp, kind), kind, jitter_s=JITTER_S)
        result = import_bag(bag, tmp / "logs")
        out[kind] = (result, read_log(result["out"], required=("t",)))
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_round_trip_values(kind, imported, sim_log):
    result, log = imported[kind]
    assert result["kind"] == kind and set(result["topics"]) == {"steering", "wheel_speed", "imu", "twist",
                                                                  "twist_cmd", "pose"}
    assert abs(len(log) - len(sim_log)) <= 2 and log.sample_period_s == 0.05
    assert np.allclose(np.diff(log["t"]), 0.05, atol=1e-12)
    offset = log.meta["imported"]["clock_time_of_row0_s"] - CLOCK0_S   # row 0 in the simulated log's time
    for name in COMPARED:
        ref = np.interp(log["t"] + offset, sim_log["t"], sim_log[name])
        rate = np.max(np.abs(np.diff(sim_log[name]))) / 0.05
        tol = rate * 2 * JITTER_S + 1e-6 * (1 + np.max(np.abs(ref)))   # stamps jitter both ways; float32 fields
        assert np.max(np.abs(log[name] - ref)) <= tol, name
    yaw_ref = np.interp(log["t"] + offset, sim_log["t"], np.unwrap(sim_log["yaw"]))
    assert np.max(np.abs(np.angle(np.exp(1j * (log["yaw"] - yaw_ref))))) < 0.01
    # what a real log cannot hold is left out, not invented, and the metadata says so
    for name in ("path_curvature_preview", "lateral_error", "compensation", "throttle"):
        assert name not in log.columns and name in log.meta["imported"]["missing_columns"]
    assert log.meta["imported"]["nominal_source"] == "cmd"
    assert np.array_equal(log["steering_wheel_angle_cmd_nominal"], log["steering_wheel_angle_cmd"])


@pytest.mark.parametrize("kind", KINDS)
def test_analyze_finds_the_same_delay(kind, imported, sim_log):
    original = analyze([sim_log])
    result = analyze([imported[kind][1]])
    assert result["delay"]["tau_hat"] == original["delay"]["tau_hat"]
    assert abs(result["delay"]["tau_hat_refined"] - original["delay"]["tau_hat_refined"]) < 0.01
    assert abs(result["delay"]["delay_share"] - original["delay"]["delay_share"]) < 0.02
    assert result["preset_support"]["paper"] == []
    assert result["preset_support"]["default"] == ["path_curvature_preview"]
    assert "path_curvature_preview" not in result["ranking"]["preset_tap_r2"] and \
        "paper" in result["ranking"]["preset_tap_r2"]


def test_nominal_from_twist_command(sim_log, tmp_path):
    """--nominal twist rebuilds the nominal command by Dataspeed yaw control; the sim used the same law."""
    bag = write_bag(sim_log.columns, tmp_path / "d.bag", "rosbag1", jitter_s=0.0)
    log = read_log(import_bag(bag, tmp_path / "logs", nominal="twist")["out"], required=("t",))
    offset = log.meta["imported"]["clock_time_of_row0_s"] - CLOCK0_S
    assert offset == pytest.approx(0.05, abs=1e-6)   # /vehicle/cmd_vel has no header: recorded 3 ms late
    ref = np.interp(log["t"] + offset, sim_log["t"], sim_log["steering_wheel_angle_cmd_nominal"])
    rate = np.max(np.abs(np.diff(sim_log["steering_wheel_angle_cmd_nominal"]))) / 0.05
    # the sim's own law on the recorded inputs: only the command's 3 ms recording lag remains
    assert np.max(np.abs(log["steering_wheel_angle_cmd_nominal"] - ref)) < rate * 0.003 + 1e-4
    none = read_log(import_bag(bag, tmp_path / "none", nominal="none")["out"], required=("t",))
    assert "steering_wheel_angle_cmd_nominal" not in none.columns
    assert analyze([none])["ranking"] is None


def test_train_and_evaluate_accept_imported_logs(imported, tmp_path, capsys):
    logs = [imported[k][0]["out"] for k in ("rosbag1", "mcap")]
    assert cli_main(["train", *logs, "--features", "paper", "--ensemble", "1", "--epochs", "2",
                     "--out", str(tmp_path / "m")]) == 0
    assert cli_main(["evaluate", str(tmp_path / "m"), imported["rosbag2"][0]["out"], "--out",
                     str(tmp_path / "ev")]) == 0
    capsys.readouterr()
    assert cli_main(["train", *logs, "--out", str(tmp_path / "m2")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "path_curvature_preview" in err and "--features paper" in err


def _fails(args: list[str], capsys) -> str:
    capsys.readouterr()
    assert cli_main(["import", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    return err


def test_bag_without_steering_report(sim_log, tmp_path, capsys):
    bag = write_bag(sim_log.columns, tmp_path / "d.bag", "rosbag1", skip=("/vehicle/steering_report",))
    err = _fails([str(bag), "--out", str(tmp_path / "o")], capsys)
    assert "no steering report on /vehicle/steering_report" in err and "--topic steering=" in err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_topic_of_the_wrong_type(sim_log, tmp_path, capsys):
    bag = write_bag(sim_log.columns, tmp_path / "d", "rosbag2", retype={"/vehicle/steering_report": "imu"})
    err = _fails([str(bag), "--out", str(tmp_path / "o")], capsys)
    assert "carries sensor_msgs/msg/Imu, expected dbw_mkz_msgs/msg/SteeringReport" in err
    # an optional topic of the wrong type is skipped with a warning
    bag2 = write_bag(sim_log.columns, tmp_path / "d2", "rosbag2", retype={"/vehicle/wheel_speed_report": "imu"})
    r = import_bag(bag2, tmp_path / "o2")
    assert "wheel_speed" not in r["topics"] and any("skipped wheel_speed" in w for w in r["warnings"])
    assert "wheel_speed_fl" not in read_log(r["out"], required=("t",)).columns


def test_unknown_message_type_is_not_used(sim_log, tmp_path, capsys):
    """Mapping a role to a topic whose type simcar does not know: one line, naming the type."""
    bag = write_bag(sim_log.columns, tmp_path / "d.bag", "rosbag1")
    err = _fails([str(bag), "--out", str(tmp_path / "o"), "--topic", "steering=/vehicle/twist"], capsys)
    assert "carries geometry_msgs/msg/TwistStamped" in err
    r = import_bag(bag, tmp_path / "o3", topics=parse_topic_map(["imu=/vehicle/twist"]))
    assert "imu" not in r["topics"] and any("skipped imu" in w for w in r["warnings"])
    with pytest.raises(SimcarError, match="ROLE=/topic"):
        parse_topic_map(["bogus=/x"])


@pytest.mark.parametrize("kind", ("rosbag1", "mcap"))
def test_truncated_file(kind, sim_log, tmp_path, capsys):
    bag = write_bag(sim_log.columns, _bag_path(tmp_path, kind), kind)
    data = bag.read_bytes()
    cut = tmp_path / ("cut.bag" if kind == "rosbag1" else "cut.mcap")
    cut.write_bytes(data[: len(data) // 2])
    err = _fails([str(cut), "--out", str(tmp_path / "o")], capsys)
    assert "truncated or damaged" in err
    assert not (tmp_path / "o").exists() or not list((tmp_path / "o").iterdir())   # no half-written log


def test_clock_jump_keeps_the_longest_stretch(sim_log, tmp_path):
    bag = write_bag(sim_log.columns, tmp_path / "d.bag", "rosbag1", jitter_s=0.0, stamp_shift={200: 30.0})
    r = import_bag(bag, tmp_path / "o")
    assert any("clock jump" in w and "skipped 200 steering" in w for w in r["warnings"])
    assert abs(r["rows"] - (len(sim_log) - 200)) <= 2
    back = write_bag(sim_log.columns, tmp_path / "b.bag", "rosbag1", jitter_s=0.0, stamp_shift={500: -5.0})
    r = import_bag(back, tmp_path / "o2")
    assert any("clock jump" in w for w in r["warnings"]) and abs(r["rows"] - 500) <= 2
    log = read_log(r["out"], required=("t",))
    first = int(round((log.meta["imported"]["clock_time_of_row0_s"] - CLOCK0_S) / 0.05))   # rows trimmed
    assert np.max(np.abs(log["steering_wheel_angle"] - sim_log["steering_wheel_angle"][first:first + len(log)])) < 1e-5


def test_bad_options_and_existing_output(imported, tmp_path, capsys):
    result, _ = imported["rosbag1"]
    out_dir = str(Path(result["out"]).parent)
    err = _fails([result["bag"], "--out", out_dir], capsys)
    assert "already exists" in err and "--force" in err
    assert "--max-gap" in _fails([result["bag"], "--out", str(tmp_path), "--max-gap", "0.01"], capsys)
    assert "does not exist" in _fails([str(tmp_path / "nope.bag"), "--out", str(tmp_path)], capsys)
    assert "neither" in _fails([out_dir + "/drive.parquet", "--out", str(tmp_path)], capsys)
