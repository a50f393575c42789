"""Bad input through the command line, every sub-command: exit 2, one line on stderr naming the
problem, no traceback, and nothing created or changed on disk.

Each case runs `python -m simcar ...` in a folder of its own holding only its inputs; the folder's
files (size, mtime, hash) are snapshotted before and after. The subprocesses run in parallel once
per session (a module fixture); each case is then its own test.
"""
import hashlib
import json
import math
import shutil
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from subproc import run_simcar

MODEL = "model"   # the tiny model, copied into a case folder under this name
LOG = "run.parquet"   # a good log, copied likewise


@dataclass
class Case:
    """One bad input: the arguments after `simcar`, the files to prepare, what the error must name."""

    id: str
    args: list[str]
    names: str   # a word of the one-line error (case-insensitive)
    files: dict[str, Callable[["Inputs", Path], None]] = field(default_factory=dict)


@dataclass
class Inputs:
    table: pa.Table   # the good log
    model: Path


# ------------------------------------------------------------------ file builders
def good_log(inp: Inputs, path: Path) -> None:
    pq.write_table(inp.table, path)


def log_with(change: Callable[[pa.Table], pa.Table]):
    return lambda inp, path: pq.write_table(change(inp.table), path)


def set_column(name: str, values: Callable[[list], list]):
    def change(t: pa.Table) -> pa.Table:
        col = values(t.column(name).to_pylist())
        return t.set_column(t.column_names.index(name), name, pa.array(col))
    return change


def poke(value: float, at: int = 50):
    return lambda col: col[:at] + [value] + col[at + 1:]


def drop_rows(start: int, stop: int):
    return lambda t: pa.concat_tables([t.slice(0, start), t.slice(stop)])


def other_period(t: pa.Table) -> pa.Table:
    meta = json.loads(t.schema.metadata[b"simcar"])
    meta["control_period_s"] = 0.1
    t = set_column("t", lambda col: [2 * v for v in col])(t)
    return t.replace_schema_metadata({b"simcar": json.dumps(meta).encode()})


def other_track_version(t: pa.Table) -> pa.Table:
    meta = json.loads(t.schema.metadata[b"simcar"])
    meta["track_fingerprint"] = "0" * 16
    return t.replace_schema_metadata({b"simcar": json.dumps(meta).encode()})


def raw(data: bytes):
    return lambda inp, path: path.write_bytes(data)


def text(body: str):
    return lambda inp, path: path.write_text(body)


def truncated_log(inp: Inputs, path: Path) -> None:
    good_log(inp, path)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def model_copy(edit: Callable[[Path], None] | None = None):
    def build(inp: Inputs, path: Path) -> None:
        shutil.copytree(inp.model, path)
        if edit is not None:
            edit(path)
    return build


def edit_model_json(**changes):
    def edit(path: Path) -> None:
        meta = json.loads((path / "model.json").read_text())
        meta.update(changes)
        (path / "model.json").write_text(json.dumps(meta))
    return edit


def corrupt_weights(path: Path) -> None:
    blob = bytearray((path / "weights.safetensors").read_bytes())
    blob[-8:] = b"\xff" * 8
    (path / "weights.safetensors").write_bytes(bytes(blob))


def folder(inp: Inputs, path: Path) -> None:
    path.mkdir()


def collection(inp: Inputs, path: Path) -> None:
    path.mkdir()
    good_log(inp, path / "rfs_straight_00.parquet")
    (path / "manifest.json").write_text(json.dumps({"simcar_collection": 1, "runs": []}))


def csv_track(rows: list[tuple[float, float, float]]):
    body = "x,y,speed\n" + "".join(f"{x},{y},{v}\n" for x, y, v in rows)
    return text(body)


LINE = [(10.0 * i, 0.0, 8.0) for i in range(6)]
CONFIG = {"unknown_key.toml": "[actuator]\ndead_tme_s = 0.2\n",
          "wrong_type.toml": "[actuator]\ndead_time_s = \"fast\"\n",
          "negative_delay.toml": "[actuator]\ndead_time_s = -0.1\n",
          "period.toml": "[control]\ncontrol_period_s = 0.033\n"}

CASES = [
    # logs
    Case("log missing", ["analyze", "missing.parquet"], "does not exist"),
    Case("log empty", ["analyze", "empty.parquet"], "parquet", {"empty.parquet": raw(b"")}),
    Case("log truncated", ["train", "cut.parquet", "--out", "m"], "parquet", {"cut.parquet": truncated_log}),
    Case("log not parquet", ["evaluate", MODEL, "notes.parquet"], "parquet",
         {MODEL: model_copy(), "notes.parquet": text("t,x\n0,1\n")}),
    Case("log missing column", ["train", "lacks.parquet", "--out", "m"], "steering_wheel_angle",
         {"lacks.parquet": log_with(lambda t: t.drop(["steering_wheel_angle"]))}),
    Case("log wrong dtype", ["analyze", "strings.parquet"], "vx",
         {"strings.parquet": log_with(set_column("vx", lambda c: [str(v) for v in c]))}),
    Case("log NaN", ["train", "nan.parquet", "--out", "m"], "nan",
         {"nan.parquet": log_with(set_column("vx", poke(math.nan)))}),
    Case("log inf", ["evaluate", MODEL, "inf.parquet"], "inf",
         {MODEL: model_copy(), "inf.parquet": log_with(set_column("steering_wheel_angle", poke(math.inf)))}),
    Case("log too few rows", ["train", "short.parquet", "--out", "m"], "12 rows",
         {"short.parquet": log_with(lambda t: t.slice(0, 12))}),
    Case("log gap in time", ["analyze", "gap.parquet"], "gap", {"gap.parquet": log_with(drop_rows(100, 110))}),
    Case("logs mix sample periods", ["train", "a.parquet", "b.parquet", "--out", "m"], "sample period",
         {"a.parquet": good_log, "b.parquet": log_with(other_period)}),
    Case("log from another track version", ["render", "old.parquet", "-o", "v.mp4", "--size", "320x180"],
         "another version", {"old.parquet": log_with(other_track_version)}),
    Case("unknown track", ["drive", "--track", "nowhere"], "unknown track"),
    Case("unknown architecture", ["train", LOG, "--arch", "cnn", "--out", "m"], "architecture",
         {LOG: good_log}),
    Case("unknown feature", ["train", LOG, "--features", "horsepower", "--out", "m"], "feature", {LOG: good_log}),
    Case("unknown layout", ["render", LOG, "-o", "v.mp4", "--layout", "grid"], "layout", {LOG: good_log}),
    Case("unknown sub-command", ["fly"], "invalid choice"),
    # tracks
    Case("track too few points", ["drive", "--track", "few.csv"], "at least 3",
         {"few.csv": csv_track(LINE[:2])}),
    Case("track duplicate points", ["drive", "--track", "dup.csv"], "same",
         {"dup.csv": csv_track(LINE[:3] + LINE[2:])}),
    Case("track self-crossing", ["compare", "--track", "bow.csv", "--out", "cmp"], "crosses itself",
         {"bow.csv": csv_track([(0, 0, 8), (30, 30, 8), (30, 0, 8), (0, 30, 8)])}),
    Case("track NaN coordinate", ["drive", "--track", "nan.csv"], "nan",
         {"nan.csv": csv_track(LINE[:3] + [(math.nan, 0.0, 8.0)] + LINE[4:])}),
    Case("track toml syntax", ["drive", "--track", "bad.toml"], "toml", {"bad.toml": text("[track\nname = 1\n")}),
    Case("track toml unknown segment", ["collect", "--tracks", "odd.toml", "--out", "c"], "unknown kind",
         {"odd.toml": text("[[segment]]\nkind = \"spiral\"\nlength_m = 10\n")}),
    Case("track toml zero speed", ["drive", "--track", "stop.toml"], "speed",
         {"stop.toml": text("[track]\nspeed_kmh = 0\n[[segment]]\nkind = \"straight\"\nlength_m = 50\n")}),
    # configs
    Case("config unknown key", ["drive", "--track", "dlc", "--config", "unknown_key.toml"], "unknown key",
         {"unknown_key.toml": text(CONFIG["unknown_key.toml"])}),
    Case("config wrong type", ["collect", "--config", "wrong_type.toml", "--out", "c"], "must be a number",
         {"wrong_type.toml": text(CONFIG["wrong_type.toml"])}),
    Case("config negative delay", ["drive", "--track", "dlc", "--config", "negative_delay.toml"], "impossible",
         {"negative_delay.toml": text(CONFIG["negative_delay.toml"])}),
    Case("config period not whole physics steps", ["drive", "--track", "dlc", "--config", "period.toml"],
         "physics", {"period.toml": text(CONFIG["period.toml"])}),
    Case("model missing", ["drive", "--track", "dlc", "--compensate", "--model", "nomodel"], "does not exist"),
    Case("model corrupt weights", ["evaluate", MODEL, LOG], "hash",
         {MODEL: model_copy(corrupt_weights), LOG: good_log}),
    Case("model.json tampered", ["drive", "--track", "dlc", "--compensate", "--model", MODEL], "shape",
         {MODEL: model_copy(edit_model_json(taps=7))}),
    Case("model.json not json", ["compare", "--model", MODEL, "--out", "cmp"], "corrupt",
         {MODEL: model_copy(lambda p: (p / "model.json").write_text("{"))}),
    Case("model features not in the logs", ["evaluate", MODEL, "lacks.parquet"], "yaw_rate_des",
         {MODEL: model_copy(), "lacks.parquet": log_with(lambda t: t.drop(["yaw_rate_des"]))}),
    Case("model sample period does not fit the run", ["drive", "--track", "dlc", "--compensate", "--model", MODEL],
         "sample period", {MODEL: model_copy(edit_model_json(sample_period_s=0.1))}),
    Case("model from another format version", ["evaluate", MODEL, LOG], "version",
         {MODEL: model_copy(edit_model_json(format_version=99)), LOG: good_log}),
    # outputs
    Case("output exists", ["drive", "--track", "dlc", "--out", "old.parquet"], "--force", {"old.parquet": good_log}),
    Case("output is a directory", ["drive", "--track", "dlc", "--out", "somewhere.parquet"], "directory",
         {"somewhere.parquet": folder}),
    Case("output cannot be written", ["drive", "--track", "dlc", "--out", "afile/run.parquet"], "cannot write",
         {"afile": text("a file, not a folder")}),
    Case("collect output holds a collection", ["collect", "--out", "c", "--runs", "1"], "--resume",
         {"c": collection}),
    Case("train output exists", ["train", LOG, "--out", MODEL], "--force", {LOG: good_log, MODEL: model_copy()}),
    Case("compare output is a file", ["compare", "--out", "cmp"], "is a file", {"cmp": text("x")}),
    Case("compare workers out of range", ["compare", "--workers", "0", "--out", "cmp"], "must be between 1 and", {}),
    Case("collect workers out of range", ["collect", "--workers", "0", "--out", "c"], "must be between 1 and", {}),
    Case("evaluate workers out of range", ["evaluate", "--table2", LOG, "--workers", "999"], "must be between 1 and",
         {LOG: good_log}),
    Case("roads workers out of range", ["roads", "--workers", "0"], "must be between 1 and", {}),
    Case("refine workers out of range", ["refine", LOG, "--workers", "0", "--out", "r"], "must be between 1 and",
         {LOG: good_log}),
    Case("refine residual of a missing actuator.json", ["refine", LOG, "--residual-of", "nope.json", "--out", "r"],
         "actuator.json", {LOG: good_log}),
    Case("refine residual of a file that is not an identification",
         ["refine", LOG, "--residual-of", "bad.json", "--out", "r"], "simcar identify",
         {LOG: good_log, "bad.json": lambda inputs, path: path.write_text('{"fit": {}}')}),
    Case("identify resamples out of range", ["identify", LOG, "--resamples", "-1", "--out", "a.json"], "--resamples",
         {LOG: good_log}),
    Case("identify seed out of range", ["identify", LOG, "--resamples", "2", "--seed", "-3", "--out", "a.json"],
         "--seed", {LOG: good_log}),
    Case("sweep workers out of range", ["sweep", "--workers", "999", "--out", "sw"], "must be between 1 and", {}),
    Case("sweep cpus per task out of range", ["sweep", "--cpus-per-task", "0", "--out", "sw"], "--cpus-per-task", {}),
    Case("sweep address without ray", ["sweep", "--address", "127.0.0.1:6379", "--out", "sw"], "--address needs", {}),
    Case("analyze output is a file", ["analyze", LOG, "--out", "afile"], "cannot create folder afile",
         {LOG: good_log, "afile": text("x")}),
    Case("evaluate output under a file", ["evaluate", MODEL, LOG, "--out", "afile/eval"],
         "cannot create folder afile/eval", {MODEL: model_copy(), LOG: good_log, "afile": text("x")}),
    Case("render output exists", ["render", LOG, "-o", "v.mp4", "--size", "320x180"], "--force",
         {LOG: good_log, "v.mp4": raw(b"old video")}),
    Case("video size absurd", ["render", LOG, "-o", "v.mp4", "--size", "100000x100000"], "out of range",
         {LOG: good_log}),
    Case("video size odd", ["render", LOG, "-o", "v.mp4", "--size", "321x181"], "even", {LOG: good_log}),
    Case("collect zero runs", ["collect", "--runs", "0", "--out", "c"], "at least 1"),
    Case("drive zero speed", ["drive", "--track", "dlc", "--speed", "0"], "impossible"),
    Case("drive speed not a number", ["drive", "--track", "dlc", "--speed", "fast"], "invalid float"),
    Case("train horizon not whole ticks", ["train", LOG, "--horizon", "0.07", "--out", "m"], "whole",
         {LOG: good_log}),
    Case("train empty ensemble", ["train", LOG, "--ensemble", "0", "--out", "m"], "at least 1", {LOG: good_log}),
]


def _snapshot(root: Path) -> dict[str, tuple[int, int, str]]:
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(root))] = (p.stat().st_size, p.stat().st_mtime_ns,
                                             hashlib.sha256(p.read_bytes()).hexdigest())
        else:
            out[str(p.relative_to(root)) + "/"] = (0, 0, "")
    return out


def _run(case: Case, inp: Inputs, root: Path):
    cwd = root / case.id.replace(" ", "_")
    cwd.mkdir()
    for name, build in case.files.items():
        build(inp, cwd / name)
    before = _snapshot(cwd)
    proc = run_simcar(*case.args, cwd=cwd, timeout_s=120)
    return proc, before, _snapshot(cwd)


@pytest.fixture(scope="module")
def results(tiny_collection, tiny_model, tmp_path_factory):
    inp = Inputs(pq.read_table(tiny_collection / "rfs_uturn_00.parquet"), tiny_model)   # the tiny model's held-out run
    root = tmp_path_factory.mktemp("bad_inputs")
    slow_first = sorted(CASES, key=lambda c: c.args[0] not in ("analyze", "compare", "render"))
    with ThreadPoolExecutor(max_workers=4) as pool:
        futures = {c.id: pool.submit(_run, c, inp, root) for c in slow_first}
        return {cid: f.result() for cid, f in futures.items()}


def test_the_matrix_covers_every_sub_command_with_at_least_25_cases():
    commands = {c.args[0] for c in CASES}
    assert len(CASES) >= 25
    assert {"collect", "drive", "analyze", "train", "evaluate", "compare", "render"} <= commands


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_exits_2_with_one_line_and_touches_nothing(case, results):
    proc, before, after = results[case.id]
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, f"exit {proc.returncode}; stderr:\n{proc.stderr}"
    assert "Traceback" not in proc.stderr
    assert len(lines) == 1, f"expected one line on stderr, got:\n{proc.stderr}"
    assert lines[0].startswith(f"simcar {case.args[0]}: error: ") or lines[0].startswith("simcar: error: ")
    assert case.names.lower() in lines[0].lower(), lines[0]
    assert after == before, "files were created or changed"
