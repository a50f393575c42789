"""`simcar collect`: drive the RFS tracks at varied speeds and seeds, one log per run.

The plan (`plan_runs`) assigns every run, whole, to one split: training and
validation runs drive at TRAIN_SPEED_SCALES with seeds 0-499, the held-out test
runs at TEST_SPEED_SCALES with seeds 500-999, so no test run shares a speed
scale or a seed with a training or validation run (and all are below the
tuning rule's seeds, >= 1000, and off its speed scales 0.9 / 1.1). The split is
written into each log's metadata (`split`) and into the manifest. With a varied `[world]`
(`--world everyday`) every run drives its own drawn car, the test runs cars no training run drove.
`--minutes M` sizes the training + validation driving time (default
DEFAULT_MINUTES, about 34 000 samples).

Writes `DIR/<track>_<i>.parquet` and `DIR/manifest.json`, which lists only
complete runs (it is rewritten atomically after each one). Runs are
independent, so `--workers K` spreads them over K processes; Ctrl-C keeps
every finished log and `--resume` continues where the last call stopped.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import time
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from simcar.output.json_format import write_json
from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.logs import write_log
from simcar.runtime.pools import check_workers, worker_pool
from simcar.experiments.run_options import actuator_overrides, config_from_args
from simcar.plant.tracks import load_track

DEFAULT_TRACKS = ("rfs_straight", "rfs_uturn", "rfs_slope", "rfs_esses")
"""The built-in training roads (role `training`); never an evaluation track."""
DEFAULT_MINUTES = 27.0
"""Training + validation driving time of the default collection (about 34 000 samples)."""
MAX_MINUTES = 600.0
TRAIN_SPEED_SCALES = (1.0, 0.8, 1.2, 1.4, 0.7, 1.3)
"""Training / validation run i on a track drives its speed profile scaled by TRAIN_SPEED_SCALES[i % 6]."""
TEST_SPEED_SCALES = (0.85, 1.25)
"""The held-out test runs' speed scales (one test run per scale and track): no other run uses them."""
VAL_EVERY = 5
"""Training-split run i is a validation run when i % VAL_EVERY == VAL_EVERY - 1."""
SEEDS_PER_SPLIT = 500
"""Training / validation runs get seeds 0-499, test runs 500-999."""
SPLITS = ("train", "val", "test")
TRAIN_PLANTS_FROM = 2000
TEST_PLANTS_FROM = 3000
"""With a varied `[world]` each run drives its own draw: training / validation runs plants 2000, 2001, ...,
held-out test runs plants 3000, ... (cars no training run drove, and none a comparison (0..N-1, N <= 1000)
or a tuning rule (1000, 1001) drives)."""
MANIFEST = "manifest.json"


@dataclass(frozen=True)
class RunSpec:
    """One collection run."""

    track: str
    index: int
    seed: int
    speed_scale: float
    split: str = "train"
    plant: int | None = None
    """The `[world]` draw it drives (None: the config's own plant)."""

    @property
    def file_name(self) -> str:
        prefix = "test_" if self.split == "test" else ""
        return f"{prefix}{Path(self.track).stem}_{self.index:02d}.parquet"


def _run_seed(seed: int, split: str, track_index: int, index: int) -> int:
    offset = SEEDS_PER_SPLIT if split == "test" else 0
    return offset + (seed * 7919 + track_index * 131 + index) % SEEDS_PER_SPLIT


def plan_runs(tracks: list[str], runs_per_track: int, seed: int, test_runs_per_track: int = len(TEST_SPEED_SCALES),
              varied: bool = False) -> list[RunSpec]:
    """`runs_per_track` training/validation runs per track, then `test_runs_per_track` held-out test runs
    (speed scales cycling through TEST_SPEED_SCALES); `varied`: each on its own world plant (TRAIN_PLANTS_FROM,
    TEST_PLANTS_FROM)."""
    specs = []
    for ti, track in enumerate(tracks):
        for i in range(runs_per_track):
            split = "val" if i % VAL_EVERY == VAL_EVERY - 1 else "train"
            plant = TRAIN_PLANTS_FROM + ti * runs_per_track + i if varied else None
            specs.append(RunSpec(track, i, _run_seed(seed, split, ti, i),
                                 TRAIN_SPEED_SCALES[i % len(TRAIN_SPEED_SCALES)], split, plant))
    for ti, track in enumerate(tracks):
        for j in range(test_runs_per_track):
            plant = TEST_PLANTS_FROM + ti * test_runs_per_track + j if varied else None
            specs.append(RunSpec(track, j, _run_seed(seed, "test", ti, j),
                                 TEST_SPEED_SCALES[j % len(TEST_SPEED_SCALES)], "test", plant))
    return specs


def expected_rows(spec: RunSpec, period_s: float) -> int:
    """Control ticks a run should take: the track's speed profile, scaled, integrated over its length."""
    track = load_track(spec.track)
    seconds = float(np.sum(np.diff(track.s_m) / (spec.speed_scale * track.speed_m_s[:-1])))
    return int(seconds / period_s)


def runs_for_minutes(tracks: list[str], minutes: float, period_s: float) -> int:
    """Training/validation runs per track whose expected driving time reaches `minutes`."""
    if not 0 < minutes <= MAX_MINUTES:
        raise SimcarError(f"--minutes {minutes} must be above 0 and at most {MAX_MINUTES:g}")
    per_round = sum(expected_rows(RunSpec(t, 0, 0, sc), period_s) * period_s
                    for t in tracks for sc in TRAIN_SPEED_SCALES) / len(TRAIN_SPEED_SCALES)
    return max(1, int(np.ceil(minutes * 60.0 / per_round)))


def run_one(spec: RunSpec, cfg: SimConfig, out_dir: str) -> dict[str, Any]:
    """Drive one run and write its log; returns its manifest entry."""
    from simcar.sim import simulate   # PyBullet only in the worker

    track = load_track(spec.track)
    run_cfg = cfg.replace("run", seed=spec.seed)
    if spec.plant is not None:
        run_cfg = run_cfg.replace("world", plant=spec.plant)
    result = simulate(track, run_cfg, speed_scale=spec.speed_scale, label="collect",
                      extra_meta={"speed_scale": spec.speed_scale, "collect_index": spec.index, "split": spec.split})
    path = Path(out_dir) / spec.file_name
    write_log(path, result.columns, result.meta)
    return {"file": spec.file_name, "track": track.name, "seed": spec.seed, "speed_scale": spec.speed_scale,
            "split": spec.split, "rows": len(result.columns["t"]), "status": result.status, "sha256": _sha256(path),
            **({} if spec.plant is None else {"plant": spec.plant})}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _read_manifest(out: Path) -> dict[str, Any] | None:
    path = out / MANIFEST
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError:
        raise SimcarError(f"{path} is corrupt; delete {out} or pass --force to start the collection anew") from None


def collect(out_dir: str | Path, tracks: list[str], runs_per_track: int, cfg: SimConfig, workers: int = 1,
            resume: bool = False, force: bool = False, progress: bool = True,
            test_runs_per_track: int = len(TEST_SPEED_SCALES)) -> dict[str, Any]:
    """Run the collection; returns the manifest plus `seconds` (wall time). Raises KeyboardInterrupt after
    saving what finished."""
    if runs_per_track < 1:
        raise SimcarError(f"--runs {runs_per_track} must be at least 1")
    if not 0 <= test_runs_per_track <= SEEDS_PER_SPLIT // max(len(tracks), 1):
        raise SimcarError(f"--test-runs {test_runs_per_track} must be between 0 and "
                          f"{SEEDS_PER_SPLIT // max(len(tracks), 1)}")
    check_workers(workers)
    for name in tracks:
        load_track(name)   # fail on a bad track before any work starts
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SimcarError(f"--out {out} is a file; give a folder")
    manifest = _read_manifest(out) if out.exists() else None
    if manifest is not None and not resume:
        if not force:
            raise SimcarError(f"{out} already holds a collection; pass --resume to continue it "
                              "or --force to replace it")
        shutil.rmtree(out)
        manifest = None
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SimcarError(f"cannot create {out} ({exc.strerror}); choose a writable --out") from None
    if not os.access(out, os.W_OK):
        raise SimcarError(f"{out} is not writable; choose a writable --out")
    specs = plan_runs(tracks, runs_per_track, cfg.run.seed, test_runs_per_track, cfg.world.preset != "nominal")
    done = {e["file"]: e for e in (manifest or {}).get("runs", []) if (out / e["file"]).exists()}
    manifest = {"simcar_collection": 1, "seed": cfg.run.seed, "config": cfg.to_dict(), "tracks": tracks,
                "runs_per_track": runs_per_track,
                "test_runs_per_track": test_runs_per_track, "runs": []}
    todo = [s for s in specs if s.file_name not in done]

    def save() -> None:
        order = {s.file_name: i for i, s in enumerate(specs)}
        manifest["runs"] = sorted(done.values(), key=lambda e: order.get(e["file"], 1 << 30))
        manifest["total_rows"] = sum(e["rows"] for e in manifest["runs"])
        write_json(out / MANIFEST, manifest)

    t_start = time.perf_counter()
    save()
    bar = tqdm(total=len(specs), initial=len(specs) - len(todo), desc="collect", unit="run",
               disable=not progress, file=sys.stderr)
    try:
        if workers == 1:
            for spec in todo:
                entry = run_one(spec, cfg, str(out))
                done[entry["file"]] = entry
                save()
                bar.update()
        else:
            with worker_pool(workers) as pool:
                futures = [pool.submit(run_one, spec, cfg, str(out)) for spec in todo]
                try:
                    for fut in as_completed(futures):
                        entry = fut.result()
                        done[entry["file"]] = entry
                        save()
                        bar.update()
                except BaseException:
                    for f in futures:
                        f.cancel()
                    pool.shutdown(wait=True)   # runs already started finish: list them too
                    for f in futures:
                        if f.done() and not f.cancelled() and f.exception() is None:
                            done[f.result()["file"]] = f.result()
                    save()
                    raise
    finally:
        bar.close()
        _remove_temp_files(out)
    manifest["rows_by_split"] = {sp: sum(e["rows"] for e in manifest["runs"] if e.get("split") == sp) for sp in SPLITS}
    write_json(out / MANIFEST, manifest)
    return dict(manifest, seconds=round(time.perf_counter() - t_start, 1))   # the time is not written: same input, same file


def _remove_temp_files(out: Path) -> None:
    for tmp in out.glob(".*.tmp"):
        tmp.unlink(missing_ok=True)


def main(args) -> int:
    cfg = config_from_args(args.config, args.seed, args.no_delay, actuator_overrides(args), sensors=args.sensors)
    if args.world is not None:
        cfg = cfg.replace("world", preset=args.world)
    tracks = list(args.tracks or DEFAULT_TRACKS)
    if args.runs is not None and args.minutes is not None:
        raise SimcarError("give either --runs or --minutes, not both")
    runs = args.runs if args.runs is not None else \
        runs_for_minutes(tracks, DEFAULT_MINUTES if args.minutes is None else args.minutes, cfg.control.control_period_s)
    try:
        manifest = collect(args.out, tracks, runs, cfg, args.workers, args.resume, args.force,
                           test_runs_per_track=args.test_runs)
    except KeyboardInterrupt:
        kept = _read_manifest(Path(args.out)) or {"runs": []}
        print(f"simcar collect: interrupted; kept {len(kept['runs'])} complete run(s) in {args.out}; "
              "continue with --resume", file=sys.stderr)
        return 130
    statuses = {}
    for e in manifest["runs"]:
        statuses[e["status"]] = statuses.get(e["status"], 0) + 1
    by_split = manifest["rows_by_split"]
    print(f"collected {len(manifest['runs'])} runs, {manifest['total_rows']} samples (train {by_split['train']}, "
          f"val {by_split['val']}, test {by_split['test']}) into {args.out} in {manifest['seconds']:.1f} s "
          f"({', '.join(f'{n} {s}' for s, n in sorted(statuses.items()))})")
    return 0
