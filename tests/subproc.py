"""Running `simcar` as a child process, as a user would: exit status, stderr, SIGINT."""
import os
import signal
import subprocess
import sys
from pathlib import Path


def simcar_cmd(*args) -> list[str]:
    """The command line of `simcar ARGS` in this interpreter."""
    return [sys.executable, "-m", "simcar", *map(str, args)]


def child_env() -> dict[str, str]:
    return dict(os.environ, MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")


def run_simcar(*args, cwd: Path, timeout_s: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(simcar_cmd(*args), cwd=cwd, env=child_env(), capture_output=True, text=True,
                          timeout=timeout_s)


def start_simcar(*args, cwd: Path) -> subprocess.Popen:
    """`simcar ARGS` as a child in its own process group (so a SIGINT can reach the whole group)."""
    return subprocess.Popen(simcar_cmd(*args), cwd=cwd, env=child_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def interrupt(proc: subprocess.Popen, group: bool = False, timeout_s: float = 60) -> tuple[int, str, str]:
    """SIGINT to the child (or to its group, as a terminal's Ctrl-C); wait; (rc, stdout, stderr)."""
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=timeout_s)
    return proc.returncode, out, err
