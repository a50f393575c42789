"""Without torch (the `train` extra), simcar drives with the committed model, and training says
in one line what to install."""
import json
import subprocess
import sys


NO_TORCH = "import sys; sys.modules['torch'] = None; from simcar.cli import main; sys.exit(main(sys.argv[1:]))"


def run_without_torch(*args, cwd):
    return subprocess.run([sys.executable, "-c", NO_TORCH, *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def test_drive_with_the_committed_model_needs_no_torch(tmp_path):
    proc = run_without_torch("drive", "--track", "dlc", "--compensate", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["status"] == "completed" and result["scenario"]["compensator"] == "learned"
    assert result["compensator_faults"] == 0
    assert result["max_abs_lateral_error"] < 0.15   # the learned compensator at work (delayed baseline: 0.19 m)


def test_training_without_torch_names_the_extra(tmp_path):
    logs = tmp_path / "logs"
    drive = run_without_torch("drive", "--track", "rfs_uturn", "--out", str(logs / "a.parquet"), cwd=tmp_path)
    assert drive.returncode == 0, drive.stderr
    proc = run_without_torch("train", str(logs), "--out", str(tmp_path / "m"), cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "simcar[train]" in lines[0], proc.stderr
    assert not (tmp_path / "m").exists()
