"""Packaging hook: the repository's top-level `urdf/`, `tracks/` and `models/` go into the wheel as
`simcar/data/<folder>` (package data, found by simcar.resources), so there is one copy of each in
the repository and an installed simcar works from any folder. Everything else is in pyproject.toml."""
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

SHIPPED = ("urdf", "tracks", "models")


class BuildWithData(build_py):
    def run(self):
        super().run()
        root = Path(__file__).resolve().parent
        for name in SHIPPED:
            target = Path(self.build_lib) / "simcar" / "data" / name
            if target.exists():
                shutil.rmtree(target)
            shutil.copytree(root / name, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))


setup(cmdclass={"build_py": BuildWithData})
