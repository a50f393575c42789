"""Logs: Parquet round trip, schema, metadata, atomic writes, and read_log's refusals."""
import json
import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from simcar import __version__
from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.logs import (EXTRA_COLUMNS, METADATA_KEY, REQUIRED_COLUMNS, check_finite, find_logs, read_log,
                         read_meta, write_log)
from simcar.sim import COLUMNS, simulate
from simcar.plant.tracks import load_track

ISSUE_COLUMNS = (
    "t, x, y, z, yaw, qx, qy, qz, qw, vx, vy, vz, wx, wy, wz, ax, ay, az, steering_wheel_angle_cmd_nominal, "
    "steering_wheel_angle_cmd, steering_wheel_angle, steering_wheel_torque, wheel_speed_fl, wheel_speed_fr, "
    "wheel_speed_rl, wheel_speed_rr, turning_radius, v_des, yaw_rate_des, throttle, brake, s, lateral_error, "
    "heading_error, compensation, predicted_error").split(", ")


def synthetic(n=50, period=0.05):
    cols = {name: np.sin(np.arange(n) * 0.1 + i) for i, name in enumerate(REQUIRED_COLUMNS)}
    cols["t"] = np.arange(n) * period
    cols["predicted_error"] = np.full(n, np.nan)
    return cols


def write_table(path, cols, meta=None):
    table = pa.table({k: pa.array(v) for k, v in cols.items()})
    if meta is not None:
        table = table.replace_schema_metadata({METADATA_KEY: json.dumps(meta).encode()})
    pq.write_table(table, path)
    return path


@pytest.fixture(scope="module")
def run():
    return simulate(load_track("dlc"), SimConfig().replace("run", seed=11))


def test_required_columns_are_the_issues_list():
    assert list(REQUIRED_COLUMNS) == ISSUE_COLUMNS
    assert COLUMNS[:len(REQUIRED_COLUMNS)] == REQUIRED_COLUMNS
    assert not set(EXTRA_COLUMNS) & set(REQUIRED_COLUMNS)


def test_round_trip_keeps_every_column_bit_for_bit(tmp_path, run):
    path = write_log(tmp_path / "run.parquet", run.columns, run.meta)
    log = read_log(path)
    assert list(log.columns) == list(COLUMNS)
    for name in COLUMNS:
        np.testing.assert_array_equal(log[name], run.columns[name], err_msg=name)
    assert len(log) == len(run.columns["t"])
    assert log.sample_period_s == 0.05
    assert log.path == path


def test_schema_every_required_column_is_float64(tmp_path, run):
    path = write_log(tmp_path / "run.parquet", run.columns, run.meta)
    schema = pq.read_schema(path)
    for name in REQUIRED_COLUMNS:
        assert schema.field(name).type == pa.float64(), name
    assert pq.read_metadata(path).num_rows == len(run.columns["t"])


def test_simulated_log_obeys_the_conventions(run):
    c = run.columns
    assert np.all(np.diff(c["t"]) == pytest.approx(0.05))
    assert np.all(c["compensation"] == 0.0) and np.all(np.isnan(c["predicted_error"]))
    required_but_nan = {"predicted_error"}
    for name in set(REQUIRED_COLUMNS) - required_but_nan:
        assert np.all(np.isfinite(c[name])), name
    q = np.column_stack([c["qx"], c["qy"], c["qz"], c["qw"]])
    assert np.linalg.norm(q, axis=1) == pytest.approx(np.ones(len(q)))
    assert np.mean(c["az"]) == pytest.approx(9.81, abs=0.3)      # an IMU reads +g upwards at rest
    assert np.all((0 <= c["throttle"]) & (c["throttle"] <= 1) & (0 <= c["brake"]) & (c["brake"] <= 1))
    assert np.all(np.abs(c["steering_wheel_angle_cmd"]) <= 8.2)


def test_metadata_holds_config_seed_version_track(tmp_path, run):
    path = write_log(tmp_path / "run.parquet", run.columns, run.meta)
    for meta in (read_meta(path), read_log(path).meta):
        assert meta["seed"] == 11
        assert meta["simcar_version"] == __version__
        assert meta["track"] == "dlc"
        assert meta["status"] == "completed"
        assert meta["config"] == SimConfig().replace("run", seed=11).to_dict()
        assert meta["config"]["run"]["seed"] == 11
        assert meta["log_format_version"] == 1
        assert meta["metrics"]["max_abs_lateral_error"] == pytest.approx(run.metrics["max_abs_lateral_error"])


def test_write_is_atomic_and_leaves_no_temporary_file(tmp_path, run):
    path = write_log(tmp_path / "sub" / "run.parquet", run.columns, run.meta)
    assert sorted(p.name for p in path.parent.iterdir()) == ["run.parquet"]


def test_write_refuses_missing_columns_and_directories(tmp_path):
    cols = synthetic()
    del cols["brake"]
    with pytest.raises(SimcarError, match="brake"):
        write_log(tmp_path / "x.parquet", cols, {})
    with pytest.raises(SimcarError, match="directory"):
        write_log(tmp_path, synthetic(), {})
    assert list(tmp_path.iterdir()) == []


def test_write_to_an_unwritable_place_is_a_simcar_error():
    with pytest.raises(SimcarError, match="cannot write"):
        write_log("/proc/simcar-test.parquet", synthetic(), {})


def test_read_log_missing_column(tmp_path):
    cols = synthetic()
    del cols["lateral_error"]
    path = write_table(tmp_path / "x.parquet", cols, {"control_period_s": 0.05})
    with pytest.raises(SimcarError, match="lateral_error"):
        read_log(path)


def test_read_log_nan_in_time(tmp_path):
    cols = synthetic()
    cols["t"][10] = math.nan
    with pytest.raises(SimcarError, match="time"):
        read_log(write_table(tmp_path / "x.parquet", cols, {"control_period_s": 0.05}))


def test_nan_in_a_signal_is_refused_where_finite_values_are_needed(tmp_path):
    cols = synthetic()
    cols["steering_wheel_angle"][5] = math.nan
    log = read_log(write_table(tmp_path / "x.parquet", cols, {"control_period_s": 0.05}))   # NaN may be logged
    check_finite(log, ["steering_wheel_angle_cmd"])
    with pytest.raises(SimcarError, match="steering_wheel_angle.*NaN"):
        check_finite(log, ["steering_wheel_angle"])


@pytest.mark.parametrize("change", ["gap", "jitter", "backwards", "repeat"])
def test_read_log_time_gap_or_disorder(tmp_path, change):
    cols = synthetic()
    t = cols["t"]
    if change == "gap":
        t[20:] += 0.05
    elif change == "jitter":
        t[7] += 0.01
    elif change == "backwards":
        t[30] = t[28]
    else:
        t[12] = t[11]
    with pytest.raises(SimcarError, match="time"):
        read_log(write_table(tmp_path / "x.parquet", cols, {"control_period_s": 0.05}))


def test_read_log_other_refusals(tmp_path):
    with pytest.raises(SimcarError, match="does not exist"):
        read_log(tmp_path / "nope.parquet")
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"not parquet at all")
    with pytest.raises(SimcarError, match="not a readable Parquet"):
        read_log(junk)
    with pytest.raises(SimcarError, match="folder"):
        read_log(tmp_path)
    short = synthetic(n=1)
    with pytest.raises(SimcarError, match="fewer than 2 rows"):
        read_log(write_table(tmp_path / "short.parquet", short, {"control_period_s": 0.05}))
    text = synthetic()
    text["throttle"] = np.array(["a"] * 50)
    with pytest.raises(SimcarError, match="throttle"):
        read_log(write_table(tmp_path / "text.parquet", text, {"control_period_s": 0.05}))
    bad_meta = tmp_path / "meta.parquet"
    table = pa.table({k: pa.array(v) for k, v in synthetic().items()})
    pq.write_table(table.replace_schema_metadata({METADATA_KEY: b"{not json"}), bad_meta)
    with pytest.raises(SimcarError, match="corrupt"):
        read_log(bad_meta)


def test_find_logs_expands_folders_and_refuses_nothing(tmp_path):
    write_table(tmp_path / "b.parquet", synthetic())
    write_table(tmp_path / "a.parquet", synthetic())
    (tmp_path / ".hidden.parquet").write_bytes(b"")
    assert [p.name for p in find_logs([tmp_path])] == ["a.parquet", "b.parquet"]
    with pytest.raises(SimcarError, match="does not exist"):
        find_logs([tmp_path / "nope"])
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SimcarError, match="no .parquet logs"):
        find_logs([empty])
