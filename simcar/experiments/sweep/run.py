"""`simcar sweep`: the comparison over every plant variant x speed x seed x track.

The method is data-driven, so each plant variant gets its own data and model:
collect the RFS set with that plant, train the default TDNN ensemble on it (horizon
from the delay analysis of that data), choose kp for it by the gain rule of
`simcar/experiments/tuning.py` (on the RFS tracks), then run the comparison's SWEEP_RUNS
in every cell. The grid comes from simcar.experiments.sweep.grid; every collection,
training, gain search and cell is one task of the backend (simcar.runtime.backends:
a local process pool, or Ray). Each finished cell is appended to `DIR/cells.jsonl`
(flushed and fsynced) as it completes, so `--resume` recomputes nothing that finished;
a failed cell is recorded with its error and the others go on. Writes `sweep.json`
(cells in plan order), `sweep.md` and `sweep_heatmap.png` into DIR.

Fault injection for tests: with SIMCAR_SWEEP_CRASH_ONCE=FILE the first cell task to
start creates FILE and kills its own worker process (os._exit) before computing.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from simcar.config import SimConfig, load_config
from simcar.errors import SimcarError
from simcar.experiments.collect import DEFAULT_TRACKS, collect
from simcar.experiments.compare import summarise
from simcar.experiments.contenders import ComparisonSpec, run_comparison
from simcar.output.json_format import dumps, rounded
from simcar.runtime.backends import check_backend, make_backend
from simcar.experiments.sweep.grid import Grid, load_grid_file, make_grid, plan, plan_text
from simcar.experiments.sweep.report import aggregate, markdown, plot_heatmap
from simcar.logs import find_logs, read_log
from simcar.output.atomic import atomic_write_text
from simcar.plant.tracks import load_track

CELLS_FILE = "cells.jsonl"
CRASH_ENV = "SIMCAR_SWEEP_CRASH_ONCE"


def _error(exc: BaseException) -> dict[str, str]:
    return {"error": f"{type(exc).__name__}: {exc}".splitlines()[0][:500]}


def collect_task(job: dict[str, Any]) -> dict[str, Any]:
    """Collect the RFS set for one plant variant into OUT/plant_KEY/collect (resumes a partial one)."""
    try:
        work = Path(job["out"]) / f"plant_{job['key']}"
        work.mkdir(parents=True, exist_ok=True)
        atomic_write_text(work / "stamp.json", json.dumps({"config": job["cfg"].to_dict(), "runs": job["runs"]},
                                                          sort_keys=True))
        collect(work / "collect", list(DEFAULT_TRACKS), job["runs"], job["cfg"], workers=1, resume=True,
                progress=False)
        return {"collection": str(work / "collect")}
    except Exception as exc:
        return _error(exc)


def train_task(job: dict[str, Any]) -> dict[str, Any]:
    """Train the variant's model on its collection into OUT/plant_KEY/model (kept when it exists), and
    identify its actuator (OUT/plant_KEY/actuator.json): the model the variant's MPC is told."""
    from simcar.learn.actuator_id import identify, mpc_values
    from simcar.learn.nn.artifact import save_artifact
    from simcar.learn.nn.train import train_model
    try:
        work = Path(job["out"]) / f"plant_{job['key']}"
        logs = None
        if not (work / "model" / "model.json").exists():
            logs = [read_log(p) for p in find_logs([work / "collect"])]
            save_artifact(train_model(logs, ensemble=job["ensemble"], max_epochs=job["epochs"]), work / "model",
                          force=True)
        if not (work / "actuator.json").exists():
            logs = logs or [read_log(p) for p in find_logs([work / "collect"])]
            atomic_write_text(work / "actuator.json",
                              dumps(identify([lg for lg in logs if lg.meta.get("split") == "train"]), digits=None))
        return {"model": f"plant_{job['key']}/model",
                "mpc": mpc_values(json.loads((work / "actuator.json").read_text()))}
    except Exception as exc:
        return _error(exc)


def gains_task(job: dict[str, Any]) -> dict[str, Any]:
    """The gain rule over kp for one config (ki, kd as in the config); cached in OUT/plant_KEY/gains_KEY.json."""
    from simcar.experiments.tuning import choose_gains
    try:
        cfg, path = job["cfg"], Path(job["out"]) / f"plant_{job['collection']}" / f"gains_{job['key']}.json"
        if not path.exists():
            if len(job["kp"]) == 1:   # nothing to choose
                gains = {"kp": job["kp"][0], "ki": cfg.compensator.ki, "kd": cfg.compensator.kd, "score": None}
            else:
                gains = choose_gains(Path(job["out"]) / job["model"], cfg, tuple(job["kp"]),
                                     (cfg.compensator.ki,), (cfg.compensator.kd,))
            atomic_write_text(path, json.dumps(gains))
        return {"gains": json.loads(path.read_text())}
    except Exception as exc:
        return _error(exc)


def speed_args(track_name: str, speed_kmh: float) -> tuple[float | None, float]:
    """(speed override m/s, speed scale): constant speed on constant-speed tracks; on tracks
    with curves slower than their straights, the profile is scaled so its top speed is speed_kmh."""
    track = load_track(track_name)
    top = float(np.max(track.speed_m_s))
    if np.ptp(track.speed_m_s) < 1e-6:
        return speed_kmh / 3.6, 1.0
    return None, speed_kmh / 3.6 / top


SWEEP_RUNS = ("no_delay", "baseline", "retuned_no_delay", "retuned", "learned", "model_based", "mpc_no_delay", "mpc",
              "mpc_learned")
"""The runs of a sweep cell: the compare runs without those that only describe the default plant. Each
variant's MPC is told the actuator identified from that variant's collection, and its `mpc_learned`
uses the variant's model (trained on the baseline tracker's runs, as `learned`)."""


def cell_task(job: dict[str, Any]) -> dict[str, Any]:
    """One cell: the comparison's SWEEP_RUNS; returns the cell with its compare summary (or its error)."""
    cell = job["cell"]
    marker = job.get("crash_marker")
    if marker:
        try:
            os.close(os.open(marker, os.O_CREAT | os.O_EXCL))
            os._exit(17)
        except FileExistsError:
            pass
    try:
        gains = cell["gains"]
        run_cfg = (job["cfg"].replace("run", seed=cell["seed"])
                   .replace("compensator", kp=gains["kp"], ki=gains["ki"], kd=gains["kd"])
                   .replace("mpc", **cell["mpc"]))
        if "world" in cell:   # a drawn plant: the cell's controllers keep what the config's car gave them
            run_cfg = run_cfg.replace("world", preset=cell["world"], plant=cell["plant"])
        override, scale = speed_args(cell["track"], cell["speed_kmh"])
        model = Path(job["out"]) / cell["model"]
        results = run_comparison(load_track(cell["track"]), run_cfg,
                                 ComparisonSpec(str(model), SWEEP_RUNS, override, scale, check_model=False,
                                                mpc_model_dir=str(model)))
        return dict(cell, summary=summarise(results))
    except Exception as exc:
        return dict(cell, **_error(exc))


def read_cells(path: Path) -> dict[str, dict[str, Any]]:
    """The last record per key in cells.jsonl; a line cut short by a crash is dropped (and the file mended)."""
    if not path.exists():
        return {}
    text = path.read_text()
    records, good = {}, []
    for line in text.splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        records[rec["key"]] = rec
        good.append(line)
    if text and (not text.endswith("\n") or len(good) != len(text.splitlines())):
        atomic_write_text(path, "".join(g + "\n" for g in good))
    return records


def _stage(backend, fn, jobs: list[dict[str, Any]], desc: str, progress: bool) -> list[dict[str, Any]]:
    results: list[dict[str, Any]] = [{}] * len(jobs)
    with tqdm(total=len(jobs), desc=desc, unit="task", disable=not progress or not jobs, file=sys.stderr) as bar:
        for i, res in backend.run(fn, jobs):
            results[i] = _error(res) if isinstance(res, BaseException) else res
            bar.update()
    return results


def sweep(out_dir: str | Path, grid: Grid, cfg: SimConfig, backend: str = "local", workers: int = 2,
          address: str | None = None, resume: bool = False, force: bool = False, progress: bool = True,
          cpus_per_task: float = 1.0) -> dict[str, Any]:
    """Run the sweep (or what is left of it with resume); returns the result written to sweep.json."""
    check_backend(backend, workers, address, cpus_per_task)   # before the output folder is made
    p = plan(grid, cfg)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SimcarError(f"--out {out} is a file; give a folder")
    jsonl = out / CELLS_FILE
    if jsonl.exists() and not resume:
        if not force:
            raise SimcarError(f"{out} already holds a sweep ({CELLS_FILE}); pass --resume to continue it "
                              "or --force to start its cells anew")
        jsonl.unlink()
    out.mkdir(parents=True, exist_ok=True)
    keys = {c["key"] for c in p.cells}
    previous = {k: r for k, r in read_cells(jsonl).items() if k in keys}
    finished = {k: r for k, r in previous.items() if "summary" in r}
    todo = [c for c in p.cells if c["key"] not in finished]
    if progress:
        print(plan_text(p, len(finished)), file=sys.stderr, flush=True)
    be = make_backend(backend, workers, address, cpus_per_task)
    done = dict(finished)
    try:
        base = {"out": str(out.resolve())}
        ckeys = [k for k in p.collections if any(c["collection"] == k for c in todo)]
        cjobs = [dict(base, key=k, cfg=p.collections[k], runs=grid.collect_runs_per_track) for k in ckeys]
        cres = dict(zip(ckeys, _stage(be, collect_task, cjobs, "collect", progress)))
        tjobs = [dict(base, key=k, ensemble=grid.train_ensemble, epochs=grid.train_max_epochs)
                 for k in ckeys if "error" not in cres[k]]
        tres = dict(zip([j["key"] for j in tjobs], _stage(be, train_task, tjobs, "train", progress)))
        trained = {k: cres[k] if "error" in cres[k] else tres[k] for k in ckeys}
        gkeys = [k for k, (ck, _) in p.gain_searches.items() if ck in trained and any(c["gain_search"] == k for c in todo)]
        gjobs = [dict(base, key=k, collection=p.gain_searches[k][0], cfg=p.gain_searches[k][1], kp=list(grid.kp),
                      model=trained[p.gain_searches[k][0]].get("model")) for k in gkeys]
        gjobs_ok = [j for j in gjobs if "error" not in trained[j["collection"]]]
        gres = dict(zip([j["key"] for j in gjobs_ok], _stage(be, gains_task, gjobs_ok, "gains", progress)))
        marker = os.environ.get(CRASH_ENV)
        jobs, failed = [], []
        for c in todo:
            dep = trained[c["collection"]] if "error" in trained[c["collection"]] else gres[c["gain_search"]]
            cell = dict(c, model=trained[c["collection"]].get("model"), gains=dep.get("gains"),
                        mpc=trained[c["collection"]].get("mpc"))
            if "error" in dep:
                failed.append(dict(cell, error=f"collection, training or gain search failed: {dep['error']}"))
            else:
                jobs.append(dict(base, cell=cell, cfg=p.gain_searches[c["gain_search"]][1], crash_marker=marker))
        with open(jsonl, "a") as sink, tqdm(total=len(p.cells), initial=len(finished), desc="sweep", unit="cell",
                                            disable=not progress, file=sys.stderr) as bar:
            def record(rec: dict[str, Any]) -> None:
                rec = json.loads(json.dumps(rounded(rec, digits=None)))
                sink.write(json.dumps(rec) + "\n")
                sink.flush()
                os.fsync(sink.fileno())
                done[rec["key"]] = rec
                bar.update()
            for rec in failed:
                record(rec)
            for i, res in be.run(cell_task, jobs):
                record(dict(jobs[i]["cell"], **_error(res)) if isinstance(res, BaseException) else res)
    finally:
        be.close()
        if len(done) < len(p.cells):
            _write(out, p, done, partial=True)
    return _write(out, p, done, partial=False)


def _write(out: Path, p, done: dict[str, dict[str, Any]], partial: bool) -> dict[str, Any]:
    cells = [done[c["key"]] for c in p.cells if c["key"] in done]
    ok = [c for c in cells if "summary" in c]
    result = {"axes": {k: list(v) for k, v in p.grid.axes.items()},
              "dead_times_s": list(dict.fromkeys(c["dead_time_s"] for c in p.cells)),
              "speeds_kmh": list(p.grid.speeds_kmh), "seeds": p.grid.seeds, "tracks": list(p.grid.tracks),
              "world": p.grid.world, "plants": p.grid.plants,
              "partial": partial, "failed_cells": len(cells) - len(ok), "cells": cells,
              "aggregate": aggregate(ok) if ok else {}}
    atomic_write_text(out / "sweep.json", dumps(result, indent=1, digits=None))
    if not partial:
        atomic_write_text(out / "sweep.md", markdown(result))
        if ok:
            plot_heatmap(result, out / "sweep_heatmap.png")
    return result


def grid_from_args(args, cfg: SimConfig) -> Grid:
    """The grid file's [sweep] table with the command line's options on top."""
    values = load_grid_file(args.grid)
    for name, value in (("tracks", args.tracks), ("speeds_kmh", args.speeds), ("seeds", args.seeds),
                        ("world", args.world), ("plants", args.plants)):
        if value is not None:
            values[name] = value
    if args.dead_times is not None:
        values["axes"] = dict(values.get("axes", {}), **{"actuator.dead_time_s": args.dead_times})
    return make_grid(values, cfg)


def main(args) -> int:
    cfg = load_config(args.config)
    if args.sensors is not None:
        cfg = cfg.replace("sensors", preset=args.sensors)
    grid = grid_from_args(args, cfg)
    try:
        result = sweep(args.out, grid, cfg, args.backend, args.workers, args.address, args.resume, args.force,
                       cpus_per_task=args.cpus_per_task)
    except KeyboardInterrupt:
        print(f"simcar sweep: interrupted; finished cells kept in {args.out}/{CELLS_FILE} (and sweep.json, "
              f"partial: true), complete collections and models under {args.out}; continue with --resume",
              file=sys.stderr)
        return 130
    print(markdown(result))
    print(f"wrote {args.out}/sweep.json, sweep.md, sweep_heatmap.png, {CELLS_FILE}"
          + (f"; {result['failed_cells']} cell(s) failed, see sweep.md" if result["failed_cells"] else ""),
          file=sys.stderr)
    return 1 if result["failed_cells"] else 0
