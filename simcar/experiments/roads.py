"""`simcar roads`: the learned compensator on every evaluation road, against the uncompensated run.

Each built-in track of role `evaluation` (dlc, iso_lane_change, slalom, crest_road)
is driven twice with the same seed: delayed and uncompensated (the baseline), then
with the learned compensator. Per road: both runs' max |lateral error| and
steering oscillation, their change in %, whether the do-no-harm bounds hold (max
error at most +5 %, oscillation at most +10 % against the baseline), and the
model's prediction scores (CC, CE, RMSE) on the uncompensated run, which no
model ever trained on. Writes roads.json and roads.md.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from simcar.output.table_cells import cell
from simcar.output.json_format import dumps, write_json
from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.runtime.pools import check_workers, worker_pool
from simcar.logs import Log
from simcar.output.atomic import atomic_write_text
from simcar.metrics import change_percent
from simcar.plant.tracks import builtin_names_by_role, load_track

MAX_ERROR_BOUND_PERCENT = 5.0
OSCILLATION_BOUND_PERCENT = 10.0
"""Do no harm: the compensated run's max error and oscillation may exceed the baseline's by at most these."""
KEYS = ("max_abs_lateral_error", "steering_oscillation")


def check_road(track_name: str, model_dir: str, cfg: SimConfig) -> dict[str, Any]:
    """Baseline and compensated run of one road; their metrics, changes and the model's scores."""
    from simcar.control.learned_model import build_learned
    from simcar.learn.nn.artifact import load_artifact
    from simcar.learn.nn.data import whole_windows
    from simcar.learn.nn.scoring import strip_arrays, window_scores
    from simcar.sim import simulate

    track = load_track(track_name)
    compensator = build_learned(model_dir, cfg)
    base = simulate(track, cfg)
    comp = simulate(track, cfg, compensator=compensator)
    art = load_artifact(model_dir)
    windows = whole_windows([Log(base.columns, base.meta)], art.features, art.spec.taps, art.spec.error_taps,
                            art.horizon_ticks)
    change = {k: change_percent(base.metrics[k], comp.metrics[k]) for k in KEYS}
    return {"track": track.name, "baseline": {k: base.metrics[k] for k in KEYS + ("status",)},
            "learned": {k: comp.metrics[k] for k in KEYS + ("status",)}, "change_percent": change,
            "no_harm": bool(comp.metrics["status"] == "completed"
                            and change["max_abs_lateral_error"] <= MAX_ERROR_BOUND_PERCENT
                            and change["steering_oscillation"] <= OSCILLATION_BOUND_PERCENT),
            "prediction": strip_arrays(window_scores(art, windows))}


def check_roads(model_dir: str | Path, cfg: SimConfig, tracks: list[str] | None = None,
                workers: int = 1) -> list[dict[str, Any]]:
    """`check_road` for each road (default: every evaluation track), over `workers` processes."""
    names = list(tracks or builtin_names_by_role("evaluation"))
    check_workers(workers)
    if workers == 1:
        return [check_road(n, str(model_dir), cfg) for n in names]
    with worker_pool(min(workers, len(names))) as pool:
        return list(pool.map(check_road, names, [str(model_dir)] * len(names), [cfg] * len(names)))


def roads_markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| road | max error base -> learned (m) | change | oscillation base -> learned (rad/s) | change | "
             f"no harm (<= +{MAX_ERROR_BOUND_PERCENT:g} % / +{OSCILLATION_BOUND_PERCENT:g} %) | "
             "prediction CC | CE | curve CC | curve CE |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        b, lr, ch, p = r["baseline"], r["learned"], r["change_percent"], r["prediction"]
        lines.append(f"| {r['track']} | {b['max_abs_lateral_error']:.3f} -> {lr['max_abs_lateral_error']:.3f} | "
                     f"{ch['max_abs_lateral_error']:+.1f} % | {b['steering_oscillation']:.3f} -> "
                     f"{lr['steering_oscillation']:.3f} | {ch['steering_oscillation']:+.1f} % | "
                     f"{'yes' if r['no_harm'] else 'NO'} | {cell(p['all']['cc'])} | {cell(p['all']['ce'])} | "
                     f"{cell(p['curve']['cc'])} | {cell(p['curve']['ce'])} |")
    lines += ["", "Prediction scores: the model on the uncompensated run of each road (never trained on).", ""]
    return "\n".join(lines)


def write_roads(rows: list[dict[str, Any]], out_dir: str | Path) -> None:
    out = Path(out_dir)
    write_json(out / "roads.json", rows)
    atomic_write_text(out / "roads.md", "# Evaluation roads: learned compensator against the uncompensated run\n\n"
                      + roads_markdown(rows))


def main(args) -> int:
    from simcar.experiments.drive import DEFAULT_MODEL
    from simcar.experiments.run_options import config_from_args
    cfg = config_from_args(args.config, args.seed, sensors=args.sensors)
    model = args.model or str(DEFAULT_MODEL)
    if not Path(model).exists():
        raise SimcarError(f"model {model} does not exist; train one with `simcar train` or omit --model")
    rows = check_roads(model, cfg, args.tracks, args.workers)
    write_roads(rows, args.out)
    if args.json:
        print(dumps(rows, digits=None))
    else:
        print(roads_markdown(rows))
        print(f"wrote {Path(args.out) / 'roads.md'}, roads.json", file=sys.stderr)
    return 0 if all(r["no_harm"] for r in rows) else 1
