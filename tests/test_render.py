"""simcar render: H.264 output, replayed poses, layouts, renderer fallback, bad input.

Small on purpose: 320x180 panels and a few frames of synthetic logs.
"""
from __future__ import annotations

import math
import os
import re
import subprocess

import imageio_ffmpeg
import numpy as np
import pytest

import simcar.render.replay_scene
from simcar import cli
from simcar.render.camera import TOP_FOV_DEG, rig, tile_projections
from simcar.render.hud import chart_height_px
from simcar.logs import REQUIRED_COLUMNS, write_log
from simcar.errors import SimcarError
from simcar.render.replay import REPLAY_COLUMNS, parse_size, render_logs
from simcar.render.replay_scene import ReplayScene
from simcar.plant.tracks import load_track

W, H = 320, 180
FPS = 20
BODY_CENTRE_M = 1.44    # the car body's centre ahead of the rear axle (tools/make_urdf.py)
HUD_PX = (130, 80)      # the HUD box's extent at this size


def synthetic_log(path, duration_s=0.3, speed_m_s=10.0, weave_m=0.0, start_m=5.0, fingerprint=None,
                  label="synthetic"):
    """A car driving along the DLC track at constant speed, weaving `weave_m` either side of the path."""
    track = load_track("dlc")
    t = np.arange(0.0, duration_s + 1e-9, 0.05)
    s = start_m + speed_m_s * t
    h = np.interp(s, track.s_m, track.heading_rad)
    offset = weave_m * np.sin(2 * np.pi * 1.0 * t)
    x = np.interp(s, track.s_m, track.xyz[:, 0]) - np.sin(h) * offset
    y = np.interp(s, track.s_m, track.xyz[:, 1]) + np.cos(h) * offset
    cols = {c: np.zeros_like(t) for c in REPLAY_COLUMNS}
    cols.update(t=t, x=x, y=y, z=np.full_like(t, 0.33), yaw=h, qz=np.sin(h / 2), qw=np.cos(h / 2),
                speed=np.full_like(t, speed_m_s), vx=np.full_like(t, speed_m_s), s=s, lateral_error=offset,
                steering_wheel_angle_cmd=0.5 * np.sin(3 * t), steering_wheel_angle=0.4 * np.sin(3 * t - 0.5),
                wheel_angle_fl=s / 0.33, wheel_angle_fr=s / 0.33, wheel_angle_rl=s / 0.33, wheel_angle_rr=s / 0.33)
    assert set(REQUIRED_COLUMNS) <= set(cols)
    meta = {"track": track.name, "track_source": track.source, "control_period_s": 0.05,
            "track_fingerprint": fingerprint or track.fingerprint, "label": label, "status": "completed"}
    return write_log(path, cols, meta)


def probe(path):
    """(codec, pix_fmt, width, height, duration_s) from ffmpeg's description of the file."""
    err = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
                         capture_output=True, text=True).stderr
    stream = re.search(r"Video: (\w+).*?, (\w+)\(.*?\), (\d+)x(\d+)", err)
    h, m, s = re.search(r"Duration: (\d+):(\d+):([\d.]+)", err).groups()
    return stream.group(1), stream.group(2), int(stream.group(3)), int(stream.group(4)), \
        int(h) * 3600 + int(m) * 60 + float(s)


def frames_of(path):
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = gen.__next__()
    w, h = meta["size"]
    return np.array([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen])


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("logs")
    return {"a": synthetic_log(folder / "a.parquet", label="baseline"),
            "b": synthetic_log(folder / "b.parquet", speed_m_s=9.0, weave_m=0.5, start_m=9.0, label="learned"),
            "weave": synthetic_log(folder / "weave.parquet", duration_s=0.6, weave_m=1.5)}


@pytest.fixture(scope="module")
def side_by_side(logs, tmp_path_factory):
    out = tmp_path_factory.mktemp("video") / "sbs.mp4"
    result = render_logs([logs["a"], logs["b"]], out, size=(W, H), fps=FPS, progress=False)
    return out, result


def test_side_by_side_is_browser_h264_with_requested_size_frames_and_duration(side_by_side):
    out, result = side_by_side
    codec, pix_fmt, width, height, duration = probe(out)
    assert (codec, pix_fmt) == ("h264", "yuv420p")
    assert (width, height) == (2 * W, H + chart_height_px(H)) == tuple(result["size"])
    expected = round(0.3 * FPS) + 1
    frames = frames_of(out)
    assert len(frames) == result["frames"] == expected
    assert duration == pytest.approx(expected / FPS, abs=1.0 / FPS)
    with open(out, "rb") as fh:   # +faststart: the index (moov) comes before the media data (mdat)
        head = fh.read(4096)
    assert head.find(b"moov") != -1 and (head.find(b"mdat") == -1 or head.find(b"moov") < head.find(b"mdat"))


def test_egl_path_runs_on_this_machine(side_by_side):
    assert side_by_side[1]["renderer"] == "egl"


def test_frames_are_not_blank_and_change_while_the_car_moves(side_by_side):
    frames = frames_of(side_by_side[0]).astype(np.int16)
    panels = frames[:, :H]
    assert all(p.std() > 20 for p in panels)
    assert all(len(np.unique(p.reshape(-1, 3), axis=0)) > 50 for p in panels[:2])
    change = np.abs(np.diff(panels, axis=0)).mean(axis=(1, 2, 3))
    assert np.all(change > 0.5), change


def test_car_pixels_are_where_the_logged_pose_says(logs, tmp_path):
    from simcar.logs import read_log

    out = tmp_path / "top.mp4"
    render_logs([logs["weave"]], out, camera="top", size=(W, H), fps=FPS, progress=False)
    frames = frames_of(out)[:, :H].astype(int)
    log = read_log(logs["weave"])
    xyz = np.column_stack([log["x"], log["y"], log["z"]])
    shots = rig("top", xyz, log["yaw"], log["speed"], 1.0 / FPS)
    centre = xyz[:, :2] + BODY_CENTRE_M * np.column_stack([np.cos(log["yaw"]), np.sin(log["yaw"])])
    offsets = []
    for k, frame in enumerate(frames):
        r, g, b = frame[..., 0], frame[..., 1], frame[..., 2]
        blue = (b > 170) & (r < 130) & (b - g > 50)
        blue[:HUD_PX[1], :HUD_PX[0]] = False    # the HUD's label is blue too
        rows, cols = np.nonzero(blue)
        assert len(rows) > 50, f"frame {k}: the blue car is not in the picture"
        height_m = shots.eye_m[k, 2] - 1.2           # camera above the roof
        m_per_px = 2 * height_m * math.tan(math.radians(TOP_FOV_DEG) / 2) / H
        expect_col = W / 2 + (centre[k, 0] - shots.eye_m[k, 0]) / m_per_px
        expect_row = H / 2 - (centre[k, 1] - shots.eye_m[k, 1]) / m_per_px
        assert cols.mean() == pytest.approx(expect_col, abs=2.5)
        assert rows.mean() == pytest.approx(expect_row, abs=2.5)
        offsets.append(rows.mean() - H / 2)
    assert np.ptp(offsets) > 4, "the weave should move the car across the picture"


def test_overlay_shows_all_cars_and_the_reference_path(logs, tmp_path):
    out = tmp_path / "overlay.mp4"
    w, h = 2 * W, 2 * H     # room beside the HUD, which lists every car
    result = render_logs([logs["a"], logs["b"]], out, layout="overlay", camera="top", size=(w, h), fps=FPS,
                         labels=["one", "two"], ghost_paths=[logs["weave"]], progress=False)
    assert result["size"] == [w, h + chart_height_px(h)]
    frame = frames_of(out)[0, :h].astype(int)
    frame[:90, :330] = 0     # the HUD
    r, g, b = frame[..., 0], frame[..., 1], frame[..., 2]
    assert np.count_nonzero((b > 170) & (g > 170) & (r < 130)) > 20, "no cyan reference path"
    assert np.count_nonzero((b > 170) & (r < 130) & (b - g > 50)) > 200, "no blue first car"
    assert np.count_nonzero((r > 170) & (g < 120) & (b < 120)) > 200, "no red second car"


def test_tiny_renderer_path(logs, tmp_path):
    out = tmp_path / "tiny.mp4"
    result = render_logs([logs["a"]], out, size=(W, H), fps=FPS, renderer="tiny", progress=False)
    assert result["renderer"] == "tiny" and frames_of(out)[0, :H].std() > 20


def test_without_egl_falls_back_with_one_warning_line(logs, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(simcar.render.replay_scene, "_probe_result", (False, "no EGL display"))
    result = render_logs([logs["a"]], tmp_path / "fallback.mp4", size=(W, H), fps=FPS, progress=False)
    err = capsys.readouterr().err.strip().splitlines()
    assert result["renderer"] == "tiny"
    assert len(err) == 1 and "warning" in err[0] and "no EGL display" in err[0] and "TinyRenderer" in err[0]


def test_an_interrupted_render_leaves_no_file(logs, tmp_path, monkeypatch):
    calls = []
    original = ReplayScene.render_into

    def interrupt(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        original(self, *args, **kwargs)

    monkeypatch.setattr(ReplayScene, "render_into", interrupt)
    with pytest.raises(KeyboardInterrupt):
        render_logs([logs["a"]], tmp_path / "cut.mp4", size=(W, H), fps=FPS, progress=False)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("case", ["missing", "corrupt", "other_track_version", "layout", "camera", "odd_size",
                                  "tiny_size", "huge_size", "bad_size", "labels", "fps", "exists", "suffix",
                                  "unwritable"])
def test_bad_input_is_a_one_line_error_and_leaves_no_file(case, logs, tmp_path, capsys):
    out = tmp_path / "out" / "video.mp4"
    args = [str(logs["a"]), "-o", str(out), "--size", f"{W}x{H}"]
    if case == "missing":
        args[0] = str(tmp_path / "nope.parquet")
    elif case == "corrupt":
        args[0] = str(tmp_path / "corrupt.parquet")
        (tmp_path / "corrupt.parquet").write_bytes(b"PAR1 this is not parquet")
    elif case == "other_track_version":
        args[0] = str(synthetic_log(tmp_path / "old.parquet", fingerprint="0123456789abcdef"))
    elif case in ("layout", "camera"):
        args += [f"--{case}", "sideways"]
    elif case == "odd_size":
        args[-1] = "321x180"
    elif case == "tiny_size":
        args[-1] = "32x32"
    elif case == "huge_size":
        args[-1] = "8000x4000"
    elif case == "bad_size":
        args[-1] = "wide"
    elif case == "labels":
        args += ["--labels", "a,b"]
    elif case == "fps":
        args += ["--fps", "0"]
    elif case == "exists":
        out.parent.mkdir()
        out.write_bytes(b"keep me")
    elif case == "suffix":
        out = out.with_suffix(".avi")
        args[2] = str(out)
    elif case == "unwritable":
        if os.geteuid() == 0:
            pytest.skip("root writes to read-only folders")
        out.parent.mkdir()
        out.parent.chmod(0o500)
    try:
        try:
            rc = cli.main(["render", *args])
        except SystemExit as exc:   # argparse's own checks (--layout/--camera choices) exit from the parser
            rc = exc.code
        assert rc == 2
    finally:
        if out.parent.exists():
            out.parent.chmod(0o700)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("simcar render: error: "), err
    if case == "exists":
        assert out.read_bytes() == b"keep me"
        assert sorted(p.name for p in out.parent.iterdir()) == ["video.mp4"]
    else:
        assert not out.exists() and not (out.parent.exists() and any(out.parent.iterdir()))


def test_unwritable_output_folder_even_as_root(logs, tmp_path):
    (tmp_path / "file").write_text("a file, not a folder")
    with pytest.raises(SimcarError, match="cannot write"):
        render_logs([logs["a"]], tmp_path / "file" / "video.mp4", size=(W, H), progress=False)


def test_parse_size():
    assert parse_size("1280x720") == (1280, 720)
    for bad in ("1280", "1280x721", "64x0", "4000x720", "axb"):
        with pytest.raises(SimcarError):
            parse_size(bad)


def test_tiles_reproduce_the_whole_projection():
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.uniform(-3, 3, 200), rng.uniform(-2, 2, 200), rng.uniform(-50, -2, 200),
                              np.ones(200)])
    width, height = 1280, 720

    def pixels(proj, w, h):
        clip = points @ np.reshape(proj, (4, 4))   # column-major: row vector times matrix
        ndc = clip[:, :2] / clip[:, 3:]
        return np.column_stack([(ndc[:, 0] + 1) / 2 * w, (1 - ndc[:, 1]) / 2 * h])

    (_, _, whole), = tile_projections(width, height, 50.0, 2.0, width, height)
    full = pixels(whole, width, height)
    tiles = tile_projections(width, height, 50.0, 2.0, 1024, 768)
    assert len(tiles) == 2
    for rows, cols, proj in tiles:
        px = pixels(proj, cols.stop - cols.start, rows.stop - rows.start) + [cols.start, rows.start]
        inside = (full[:, 0] >= cols.start) & (full[:, 0] < cols.stop)
        np.testing.assert_allclose(px[inside], full[inside], atol=1e-6)


def test_chase_camera_follows_without_lag_and_damps_the_weave():
    dt, n = 0.05, 200
    t = np.arange(n) * dt
    speed = np.full(n, 10.0)
    straight = np.column_stack([10.0 * t, np.zeros(n), np.full(n, 0.33)])
    shots = rig("chase", straight, np.zeros(n), speed, dt)
    np.testing.assert_allclose(shots.target_m[:, 0] - straight[:, 0], 7.0, atol=1e-9)
    weave = straight + np.column_stack([np.zeros(n), 0.5 * np.sin(2 * np.pi * t), np.zeros(n)])
    yaw = np.arctan2(np.gradient(weave[:, 1], dt), 10.0)
    shots = rig("chase", weave, yaw, speed, dt)
    look = shots.target_m - shots.eye_m
    camera_yaw = np.arctan2(look[:, 1], look[:, 0])
    assert np.ptp(camera_yaw[50:]) < 0.3 * np.ptp(yaw[50:])


def test_painting_the_sky_instead_of_rendering_it_loses_nothing():
    from simcar.render.camera import horizon_row, view_matrix
    from simcar.render.replay_scene import CLEAR_RGB

    track = load_track("dlc")
    xyz = np.column_stack([track.xyz[200:260:10, 0], track.xyz[200:260:10, 1], np.full(6, 0.33)])
    shots = rig("chase", xyz, track.heading_rad[200:260:10], np.full(6, 10.0), 0.05)
    view = view_matrix(shots.eye_m[-1], shots.target_m[-1], shots.up)
    scene = ReplayScene(track, [(0.2, 0.5, 1.0)], [1.0], "egl", reference_path=False)
    try:
        scene.place(0, xyz[-1], (0, 0, math.sin(track.heading_rad[250] / 2), math.cos(track.heading_rad[250] / 2)),
                    (0, 0), (0, 0, 0, 0))
        full, painted = np.zeros((H, W, 3), np.uint8), np.zeros((H, W, 3), np.uint8)
        scene.render_into(full, view, shots.fov_deg, shots.near_m, eye_z_m=-math.inf)   # everything rendered
        scene.render_into(painted, view, shots.fov_deg, shots.near_m, eye_z_m=shots.eye_m[-1, 2])
    finally:
        scene.close()
    horizon = int(horizon_row(view, shots.fov_deg, H))
    assert 20 < horizon < H / 2
    assert np.all(full[:horizon - 2] == CLEAR_RGB["egl"]), "something was drawn above the horizon"
    np.testing.assert_array_equal(painted[horizon - 2:], full[horizon - 2:])
    assert not np.all(painted[:horizon - 2] == CLEAR_RGB["egl"])
