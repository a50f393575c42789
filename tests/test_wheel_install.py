"""The installed wheel behaves like the checkout: built, installed outside the checkout, driven.

Approach (offline and fast, ~15 s): copy the packaging inputs (pyproject.toml, setup.py, MANIFEST.in,
README.md, simcar/ and the top-level urdf/, tracks/, models/ that setup.py copies into the wheel) to a
temp folder and build a wheel there with `pip wheel --no-deps --no-build-isolation` (the test's own
setuptools, nothing downloaded, the checkout untouched); create a fresh venv without pip and install
the wheel into it with this interpreter's pip (`pip --python VENV install --no-deps --no-index`). The
heavy dependencies (pybullet, torch, ...) are not reinstalled: a `.pth` line in the new venv points at
this interpreter's site-packages directory. A plain path line does not run the `.pth` files found
there, so an editable install of simcar in the shared environment stays invisible and `import simcar`
resolves to the wheel (the test checks it). Then, from a temp cwd with no PYTHONPATH, the installed
`simcar` script drives the DLC with the committed model, which only works if the tracks, the URDF and
the models shipped as package data.
"""
import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=240, **kw)
    assert proc.returncode == 0, f"{cmd} failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    return proc


def test_wheel_installs_and_drives_outside_the_checkout(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for name in ("simcar", "urdf", "tracks", "models"):   # the package and the top-level folders it ships
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", dist, src])
    wheels = list(dist.glob("simcar-*.whl"))
    assert len(wheels) == 1

    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}   # pip would see the checkout's simcar
    env["MPLBACKEND"] = "Agg"
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv])
    py = venv / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", py, "install", "-q", "--no-deps", "--no-index", wheels[0]], env=env)
    site = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    (site / "_simcar_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")

    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    where = _run([py, "-c", "import simcar.resources as r; print(r.__file__); print(r.default_model_dir())"],
                 cwd=cwd, env=env).stdout.split()
    assert all(Path(p).is_relative_to(venv) for p in where), where
    proc = _run([venv / "bin" / "simcar", "drive", "--track", "dlc", "--compensate", "--json"], cwd=cwd, env=env)
    result = json.loads(proc.stdout)
    print(f"installed wheel {wheels[0].name}: drive --track dlc --compensate -> {proc.stdout.strip()}")
    assert result["status"] == "completed"
    # the installed package drives exactly as the checkout does (same model, data and plant)
    here = _run([sys.executable, "-m", "simcar", "drive", "--track", "dlc", "--compensate", "--json"])
    assert result["max_abs_lateral_error"] == json.loads(here.stdout)["max_abs_lateral_error"] < 0.2
    assert list(cwd.iterdir()) == []
    import zipfile
    names = zipfile.ZipFile(wheels[0]).namelist()
    for shipped in ("simcar/data/urdf/mkz.urdf", "simcar/data/tracks/dlc.toml", "simcar/data/models/tdnn/model.json",
                    "simcar/data/tuning/trackers.json"):
        assert shipped in names


def test_the_checkout_drives_from_its_top_level_folders(monkeypatch, capsys):
    """`urdf/`, `tracks/` and `models/` at the repository's top are the one copy: the checkout reads them,
    by name and by relative path."""
    from simcar.cli import main
    from simcar.resources import default_model_dir, tracks_dir, urdf_file
    assert tracks_dir() == ROOT / "tracks" and urdf_file() == ROOT / "urdf" / "mkz.urdf"
    assert default_model_dir() == ROOT / "models" / "tdnn"
    assert not (ROOT / "simcar" / "data" / "models").exists() and not (ROOT / "simcar" / "data" / "tracks").exists()
    monkeypatch.chdir(ROOT)
    assert main(["drive", "--track", "tracks/dlc.toml", "--compensate", "--model", "models/tdnn", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "completed"
