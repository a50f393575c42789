"""`--gui`: one clear line without a display; under Xvfb a short live run and a non-blank screenshot."""
import os
import shutil

import numpy as np
import pytest

from subproc import child_env, simcar_cmd



def test_gui_without_a_display_is_one_line_naming_xvfb_run(tmp_path, monkeypatch, capsys):
    from simcar.cli import main
    monkeypatch.delenv("DISPLAY", raising=False)
    assert main(["drive", "--track", "dlc", "--gui"]) == 2
    assert main(["compare", "--track", "dlc", "--gui", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all("xvfb-run -a simcar" in line for line in err)
    assert main(["drive", "--track", "dlc", "--screenshot", str(tmp_path / "s.png")]) == 2


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run is not installed (Debian package xvfb)")
def test_gui_under_xvfb_drives_and_saves_a_non_blank_screenshot(tmp_path):
    import subprocess
    from PIL import Image
    cfg = tmp_path / "short.toml"
    cfg.write_text("[run]\nmax_duration_s = 0.5\n")
    shot = tmp_path / "gui.png"
    env = {k: v for k, v in child_env().items() if k != "DISPLAY"}
    proc = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1280x800x24",
                           *simcar_cmd("drive", "--track", "dlc", "--gui", "--realtime", "20", "--config", cfg,
                                       "--screenshot", shot, "--screenshot-every", "0.25", "--json")],
                          env=env, capture_output=True, text=True, timeout=180, cwd=os.getcwd())
    assert proc.returncode == 1, proc.stderr[-2000:]          # 0.5 s of a 200 m track: a timeout, by design
    assert '"status": "timeout"' in proc.stdout
    image = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    assert image.shape == (540, 960, 3)
    assert image.std() > 10.0                                  # road, grass, sky and car, not one colour
    assert len(np.unique(image.reshape(-1, 3) // 32, axis=0)) >= 5
    # what the window shows: the driven trail (blue, 0.1 0.3 0.9) is drawn only in the window
    trail = (image[..., 2] > 150) & (image[..., 0] < 60) & (image[..., 1] < 110)
    assert trail.sum() > 20
    assert sorted(p.name for p in tmp_path.glob("gui*.png")) == ["gui.png", "gui_0.25s.png"]
    assert "--realtime 20 held" in proc.stderr or "held" not in proc.stderr   # said only when it fell short


def test_a_comparison_run_is_drawn_in_its_own_colour_and_name():
    from simcar.integrations.gui import TRAIL_RGB, LiveView
    from simcar.output.run_styles import RUN_LABELS, RUN_RGB
    view = LiveView()
    opts = view.options("baseline", RUN_LABELS["baseline"])
    assert set(opts) == {"plant_factory", "on_tick"}
    assert view._trail_rgb == tuple(c / 255 for c in RUN_RGB["baseline"]) and view._run_label == "delayed baseline"
    view.options()
    assert view._trail_rgb == TRAIL_RGB and view._run_label is None
