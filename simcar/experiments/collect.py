"""`simcar collect`: drive the RFS tracks at varied speeds and seeds, one log per run.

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
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.logs import atomic_write_text, write_log
from simcar.experiments.run_options import actuator_overrides, config_from_args
from simcar.plant.tracks import load_track

DEFAULT_TRACKS = ("rfs_straight", "rfs_uturn", "rfs_slope")
DEFAULT_RUNS_PER_TRACK = 4
SPEED_SCALES = (1.0, 0.8, 1.2, 1.4, 0.9, 1.1)
"""Run i on a track drives its speed profile scaled by SPEED_SCALES[i % 6]."""
MANIFEST = "manifest.json"


@dataclass(frozen=True)
class RunSpec:
    """One collection run."""

    track: str
    index: int
    seed: int
    speed_scale: float

    @property
    def file_name(self) -> str:
        return f"{Path(self.track).stem}_{self.index:02d}.parquet"


def plan_runs(tracks: list[str], runs_per_track: int, seed: int) -> list[RunSpec]:
    specs = []
    for ti, track in enumerate(tracks):
        for i in range(runs_per_track):
            specs.append(RunSpec(track, i, seed * 10007 + ti * 101 + i, SPEED_SCALES[i % len(SPEED_SCALES)]))
    return specs


def run_one(spec: RunSpec, cfg: SimConfig, out_dir: str) -> dict[str, Any]:
    """Drive one run and write its log; returns its manifest entry."""
    from simcar.sim import simulate   # PyBullet only in the worker

    track = load_track(spec.track)
    run_cfg = cfg.replace("run", seed=spec.seed)
    result = simulate(track, run_cfg, speed_scale=spec.speed_scale, label="collect",
                      extra_meta={"speed_scale": spec.speed_scale, "collect_index": spec.index})
    path = Path(out_dir) / spec.file_name
    write_log(path, result.columns, result.meta)
    return {"file": spec.file_name, "track": track.name, "seed": spec.seed, "speed_scale": spec.speed_scale,
            "rows": len(result.columns["t"]), "status": result.status, "sha256": _sha256(path)}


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
            resume: bool = False, force: bool = False, progress: bool = True) -> dict[str, Any]:
    """Run the collection; returns the manifest. Raises KeyboardInterrupt after saving what finished."""
    if runs_per_track < 1:
        raise SimcarError(f"--runs {runs_per_track} must be at least 1")
    if workers < 1 or workers > (os.cpu_count() or 1) * 4:
        raise SimcarError(f"--workers {workers} must be between 1 and {(os.cpu_count() or 1) * 4}")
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
    specs = plan_runs(tracks, runs_per_track, cfg.run.seed)
    done = {e["file"]: e for e in (manifest or {}).get("runs", []) if (out / e["file"]).exists()}
    manifest = {"simcar_collection": 1, "seed": cfg.run.seed, "config": cfg.to_dict(), "tracks": tracks,
                "runs_per_track": runs_per_track, "runs": []}
    todo = [s for s in specs if s.file_name not in done]

    def save() -> None:
        order = {s.file_name: i for i, s in enumerate(specs)}
        manifest["runs"] = sorted(done.values(), key=lambda e: order.get(e["file"], 1 << 30))
        manifest["total_rows"] = sum(e["rows"] for e in manifest["runs"])
        atomic_write_text(out / MANIFEST, json.dumps(manifest, indent=1))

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
            with ProcessPoolExecutor(max_workers=workers) as pool:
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
    return manifest


def _remove_temp_files(out: Path) -> None:
    for tmp in out.glob(".*.tmp"):
        tmp.unlink(missing_ok=True)


def main(args) -> int:
    cfg = config_from_args(args.config, args.seed, args.no_delay, actuator_overrides(args))
    tracks = list(args.tracks or DEFAULT_TRACKS)
    runs = args.runs if args.runs is not None else DEFAULT_RUNS_PER_TRACK
    try:
        manifest = collect(args.out, tracks, runs, cfg, args.workers, args.resume, args.force)
    except KeyboardInterrupt:
        kept = _read_manifest(Path(args.out)) or {"runs": []}
        print(f"simcar collect: interrupted; kept {len(kept['runs'])} complete run(s) in {args.out}; "
              "continue with --resume", file=sys.stderr)
        return 130
    statuses = {}
    for e in manifest["runs"]:
        statuses[e["status"]] = statuses.get(e["status"], 0) + 1
    print(f"collected {len(manifest['runs'])} runs, {manifest['total_rows']} samples into {args.out} "
          f"({', '.join(f'{n} {s}' for s, n in sorted(statuses.items()))})")
    return 0
