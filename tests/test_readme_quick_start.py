"""The README's quick start runs as shown, in a copy of the checkout (slow: `make test-slow`).

Every `.venv/bin/simcar ...` line of the quick start's shell block runs with this interpreter in a
temporary copy of the repository; `compare` is shortened to one seed, as a user in a hurry would
(`--seeds 0`). Each must exit 0 and leave the files it names (`--out`) behind. `make demo` is left
to the demo's own tests.
"""
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SKIP = {".venv", "runs", "data", ".git", ".pytest_cache", ".hypothesis", "build"}


def quick_start_commands() -> list[list[str]]:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1).replace("\\\n", " ")
    commands = []
    for line in block.splitlines():
        line = line.split("  #", 1)[0].strip()
        if line.startswith(".venv/bin/simcar "):
            argv = shlex.split(line)[1:]
            if argv[0] == "compare" and "--seeds" not in argv:
                argv += ["--seeds", "0"]
            commands.append(argv)
    return commands


@pytest.mark.slow
def test_the_quick_start_runs_as_shown(tmp_path):
    commands = quick_start_commands()
    assert [c[0] for c in commands] == ["drive", "drive", "compare", "render"]
    copy = tmp_path / "checkout"
    shutil.copytree(ROOT, copy, ignore=lambda d, names: [n for n in names if n in SKIP])
    for argv in commands:
        proc = subprocess.run([sys.executable, "-m", "simcar", *argv], cwd=copy, capture_output=True, text=True,
                              timeout=900)
        assert proc.returncode == 0, (argv, proc.stderr[-2000:])
        if "--out" in argv:
            assert (copy / argv[argv.index("--out") + 1]).exists(), argv
