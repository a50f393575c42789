"""`simcar export --mcap` and `compare --mcap`: read back with the mcap reader, against the logs."""
import json
import math

import numpy as np
import pytest

pytest.importorskip("mcap", reason="MCAP export needs the 'mcap' extra (pip install 'simcar[mcap]')")
pytest.importorskip("foxglove", reason="MCAP export needs foxglove-sdk (the 'mcap' extra)")
from mcap.reader import make_reader  # noqa: E402

from simcar.cli import main  # noqa: E402
from simcar.logs import read_log  # noqa: E402


def _read(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: (summary.schemas[c.schema_id].name, c.message_encoding) for c in summary.channels.values()}
        counts = {summary.channels[i].topic: n for i, n in summary.statistics.channel_message_counts.items()}
        signals: dict[str, list] = {}
        for _, channel, message in reader.iter_messages():
            if channel.topic.endswith("/signals"):
                signals.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
    return topics, counts, signals


MCAP_RUNS = ("baseline", "learned", "mpc")
"""The comparison exported: a run of each kind of tracker and compensator (each run is exported alike)."""


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp")
    assert main(["compare", "--track", "dlc", "--seeds", "0", "--runs", ",".join(MCAP_RUNS), "--out", str(out / "c"),
                 "--mcap", str(out / "runs.mcap")]) == 0
    return out


def test_compare_mcap_has_every_run_with_schemas_topics_and_counts_of_its_log(compared):
    topics, counts, signals = _read(compared / "runs.mcap")
    runs = MCAP_RUNS
    expected_schema = {"tf": ("foxglove.FrameTransforms", "protobuf"), "signals": ("simcar.Signals", "json"),
                       "driven_path": ("foxglove.PosesInFrame", "protobuf"),
                       "scene": ("foxglove.SceneUpdate", "protobuf")}
    assert topics == {f"/{r}/{k}": v for r in runs for k, v in expected_schema.items()}
    for run in runs:
        log = read_log(compared / "c" / f"{run}.parquet")
        n = len(log)
        assert counts[f"/{run}/tf"] == n and counts[f"/{run}/signals"] == n
        assert counts[f"/{run}/driven_path"] == 1 and counts[f"/{run}/scene"] == 1
        msgs = signals[f"/{run}/signals"]
        np.testing.assert_array_equal([t for t, _ in msgs], np.round(log["t"] * 1e9).astype(np.int64))
        assert set(msgs[0][1]) == set(log.columns)
        for name, values in log.columns.items():
            got = np.array([math.nan if m[name] is None else m[name] for _, m in msgs])
            np.testing.assert_array_equal(got, values)   # NaN (predicted_error) round-trips as null


def test_export_takes_labels_keeps_duplicates_apart_and_refuses_bad_input(compared, tmp_path, capsys):
    log = compared / "c" / "learned.parquet"
    out = tmp_path / "two.mcap"
    assert main(["export", str(log), str(log), "--mcap", str(out), "--labels", "My Run,My Run"]) == 0
    assert "| `/my_run_2/signals` |" in capsys.readouterr().out
    topics, counts, _ = _read(out)
    assert {t.split("/")[1] for t in topics} == {"my_run", "my_run_2"}
    assert main(["export", str(log), "--mcap", str(out)]) == 2          # exists, no --force
    assert main(["export", str(log), "--mcap", str(tmp_path / "x.bag")]) == 2
    assert main(["export", str(log), "--mcap", str(tmp_path / "y.mcap"), "--labels", "a,b"]) == 2
    err = capsys.readouterr().err
    assert "pass --force" in err and "must end in .mcap" in err and "one label per log" in err
    assert not (tmp_path / "y.mcap").exists()


def test_drive_mcap_without_out_writes_one_run(tmp_path):
    out = tmp_path / "d.mcap"
    assert main(["drive", "--track", "dlc", "--no-delay", "--mcap", str(out)]) == 0
    topics, counts, _ = _read(out)
    assert len(topics) == 4 and counts["/no_delay/tf"] > 100


def _scenes(path):
    """{topic: decoded foxglove.SceneUpdate} of the file's scene topics (protobuf, from the file's own schema)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    out = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.topic.endswith("/scene"):
                pool = descriptor_pool.DescriptorPool()
                for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                    pool.Add(file)
                cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
                out[channel.topic] = cls.FromString(message.data)
    return out


def test_each_car_is_the_bodys_box_in_its_runs_colour_with_its_name(compared):
    from simcar.output.run_styles import RUN_LABELS, RUN_RGB
    wheel_radius_m = 0.33   # base_link (the rear axle's centre) above the road
    scenes = _scenes(compared / "runs.mcap")
    colours = set()
    for run in ("baseline", "learned", "mpc"):
        (car,) = [e for e in scenes[f"/{run}/scene"].entities if e.id.endswith("_car")]
        (box,), (text,) = car.cubes, car.texts
        assert box.pose.position.z - box.size.z / 2 > -wheel_radius_m          # not into the road
        assert box.pose.position.x == pytest.approx(1.44, abs=0.05)            # the body's centre, not the axle
        assert 1.0 < box.size.z < 1.2 and 4.8 < box.size.x < 5.0
        rgb = tuple(round(255 * c) for c in (box.color.r, box.color.g, box.color.b))
        assert rgb == RUN_RGB[run] and text.text == RUN_LABELS[run]
        colours.add(rgb)
    assert len(colours) == 3
