"""Plug-in compensators: loading by module or file, the guard, drive/compare --compensator."""
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from simcar.cli import main
from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.integrations.plugins import GuardedCompensator, build_compensator, load_class
from simcar.logs import read_log, read_meta
from simcar.plant.tracks import load_track

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "my_compensator.py"


def _write(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "plug.py"
    path.write_text("import math\n" + body)
    return path


def test_example_plugin_loads_from_a_file_and_from_a_module(monkeypatch):
    cls = load_class(f"{EXAMPLE}:LeadCompensator")
    assert cls.__name__ == "LeadCompensator"
    monkeypatch.syspath_prepend(str(EXAMPLE.parent))
    assert load_class("my_compensator:LeadCompensator").__name__ == "LeadCompensator"


@pytest.mark.parametrize("spec_body, spec_cls, message", [
    ("import no_such_module_xyz\n", "C", "importing"),
    ("def broken(:\n", "C", "SyntaxError"),
    ("class D:\n    pass\n", "C", r"has no class C \(it has D\)"),
    ("class C:\n    def __init__(self, cfg, gain):\n        pass\n", "C", "the constructor needs gain"),
    ("class C:\n    def __init__(self):\n        raise RuntimeError('boom')\n", "C", "RuntimeError: boom"),
    ("class C:\n    def reset(self):\n        pass\n", "C", r"no compensate\(\) method"),
])
def test_a_broken_plugin_is_one_clear_error(tmp_path, spec_body, spec_cls, message):
    path = _write(tmp_path, spec_body)
    with pytest.raises(SimcarError, match=message):
        build_compensator(f"{path}:{spec_cls}", SimConfig(), load_track("dlc"))


def test_bad_specs_are_refused():
    for spec in ("no_colon", "missing/file.py:C", ":C", "os:path:"):
        with pytest.raises(SimcarError):
            load_class(spec)


class _Scripted:
    """Returns the scripted values in turn; an Exception instance is raised."""

    def __init__(self, script):
        self.script = list(script)

    def reset(self):
        self.k = 0

    def compensate(self, row):
        out = self.script[self.k % len(self.script)]
        self.k += 1
        if isinstance(out, Exception):
            raise out
        return out


def test_guard_zeroes_and_counts_exceptions_nan_and_malformed_returns_and_limits_authority():
    cfg = SimConfig()
    step = cfg.compensator.max_compensation_rate_rad_s * cfg.control.control_period_s
    g = GuardedCompensator(_Scripted([(0.1, 0.0), ZeroDivisionError("x"), (math.nan, 0.0), "junk",
                                      (math.inf, 0.0), 0.2, (10.0, 1.0)]), cfg)
    g.reset()
    outs = [g.compensate({"t": 0.05 * k})[0] for k in range(7)]
    assert outs[:5] == [pytest.approx(min(0.1, step)), 0.0, 0.0, 0.0, 0.0]
    assert outs[5] == pytest.approx(min(0.2, step))   # restarts from zero through the rate limit
    assert outs[6] == pytest.approx(min(10.0, outs[5] + step))
    assert g.faults == 4
    assert "ZeroDivisionError" in g.first_fault and "t = 0.05 s" in g.first_fault
    g.reset()
    assert g.faults == 0 and g.first_fault is None


def test_reset_that_raises_gives_a_run_of_zero_compensation():
    class BadReset(_Scripted):
        def reset(self):
            raise KeyError("state")

    g = GuardedCompensator(BadReset([(0.1, 0.0)]), SimConfig())
    g.reset()
    assert [g.compensate({"t": 0.0})[0] for _ in range(3)] == [0.0] * 3
    assert g.faults == 4 and "reset() raised KeyError" in g.first_fault


def test_drive_with_the_example_plugin_logs_its_compensation(tmp_path, capsys):
    out = tmp_path / "run.parquet"
    assert main(["drive", "--track", "dlc", "--compensator", f"{EXAMPLE}:LeadCompensator", "--out", str(out),
                 "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["compensator_faults"] == 0
    log = read_log(out)
    assert log.meta["compensator"] == "lead" and log.meta["label"] == "delayed + lead (plug-in)"
    cmd = log["steering_wheel_angle_cmd_nominal"]
    expected = 0.8 * np.diff(cmd, prepend=cmd[0]) / 0.05 * SimConfig().actuator.dead_time_s
    np.testing.assert_allclose(log["compensation"], expected, atol=1e-9)   # well inside the authority here


def test_compare_runs_the_plugin_beside_the_references_and_a_faulty_one_warns(tmp_path, capsys):
    path = _write(tmp_path, "class Flaky:\n    name = 'flaky'\n    def reset(self):\n        self.k = 0\n"
                            "    def compensate(self, row):\n        self.k += 1\n"
                            "        if self.k % 10 == 0:\n            raise ValueError('bad tick')\n"
                            "        return (math.nan if self.k % 10 == 5 else 0.0), math.nan\n")
    out = tmp_path / "cmp"
    # faults on 20 % of its ticks (more than MAX_PLUGIN_FAULT_SHARE): a result, marked, exit 1
    assert main(["compare", "--track", "dlc", "--out", str(out), "--compensator", f"{path}:Flaky", "--seeds", "0",
                 "--runs", "no_delay,baseline"]) == 1
    captured = capsys.readouterr()
    assert "faulty in 1" in (out / "compare.md").read_text()
    assert "plugin (seed 0): the plug-in faulted on 20 % of its ticks" in captured.err
    assert "| delayed + flaky (plug-in) |" in captured.out
    summary = json.loads((out / "compare.json").read_text())["per_seed"]["0"]
    assert set(summary) == {"no_delay", "baseline", "plugin"}
    n = len(read_log(out / "plugin.parquet"))
    assert summary["plugin"]["compensator_faults"] == sum(k % 10 in (0, 5) for k in range(1, n + 1))
    assert "warning: plug-in flaky:" in captured.err and "returned compensation nan" in captured.err
    assert "Traceback" not in captured.err
    # zero compensation everywhere: the plug-in run is the baseline, bit for bit
    base, plug = read_log(out / "baseline.parquet"), read_log(out / "plugin.parquet")
    np.testing.assert_array_equal(base["lateral_error"], plug["lateral_error"])


def test_cli_import_error_is_one_line_exit_2(tmp_path, capsys):
    path = _write(tmp_path, "raise ImportError('needs foo')\n")
    assert main(["compare", "--track", "dlc", "--out", str(tmp_path / "c"), "--compensator", f"{path}:C"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ImportError: needs foo" in err
    assert not (tmp_path / "c").exists()
    assert main(["drive", "--track", "dlc", "--compensate", "--compensator", f"{EXAMPLE}:LeadCompensator"]) == 2
    assert sys.modules.get("no_such_module_xyz") is None


# ---- plug-in trackers

def test_the_example_tracker_drives_and_compare_runs_it_beside_the_references(tmp_path, capsys):
    example = Path(__file__).resolve().parents[1] / "examples" / "my_tracker.py"
    out = tmp_path / "cmp"
    assert main(["compare", "--track", "dlc", "--out", str(out), "--seeds", "0", "--tracker",
                 f"{example}:PurePursuit", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)["per_seed"]["0"]
    assert {"retuned", "tracker_plugin"} <= set(doc)
    plug, base = read_log(out / "tracker_plugin.parquet"), read_log(out / "baseline.parquet")
    assert doc["tracker_plugin"]["status"] == "completed" and doc["tracker_plugin"]["tracker_faults"] == 0
    # another tracker really drove: another command history, on the same delayed actuator and noise
    n = min(len(plug), len(base))
    assert np.abs(plug["steering_wheel_angle_cmd"][:n] - base["steering_wheel_angle_cmd"][:n]).max() > 0.05
    assert read_meta(out / "tracker_plugin.parquet")["label"] == "delayed, tracker PurePursuit (plug-in)"


def test_a_failing_tracker_falls_back_to_the_built_in_one_tick_by_tick_and_says_so(tmp_path, capsys):
    path = _write(tmp_path, "class Flaky:\n    def __init__(self):\n        self.k = 0\n"
                            "    def plan(self, s, e_y, e_psi, v):\n        self.k += 1\n"
                            "        if self.k % 4 == 0:\n            raise RuntimeError('no plan')\n"
                            "        return (math.nan, 0.0) if self.k % 4 == 2 else (8.0, 0.0)\n")
    out = tmp_path / "run.parquet"
    assert main(["drive", "--track", "dlc", "--tracker", f"{path}:Flaky", "--out", str(out)]) in (0, 1)
    err = capsys.readouterr().err
    assert "warning: tracker plug-in Flaky:" in err and "used the built-in tracker" in err and "Traceback" not in err
    meta = read_meta(out)
    n = len(read_log(out))
    assert meta["metrics"]["tracker_faults"] == sum(k % 4 in (0, 2) for k in range(1, n + 1))


def test_a_tracker_without_plan_or_with_a_bad_constructor_is_one_line_exit_2(tmp_path, capsys):
    path = _write(tmp_path, "class NoPlan:\n    pass\n\nclass NeedsX:\n    def __init__(self, x):\n        pass\n")
    for cls, words in (("NoPlan", "has neither command(obs) nor plan() method"), ("NeedsX", "the constructor needs x")):
        assert main(["drive", "--track", "dlc", "--tracker", f"{path}:{cls}"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
