"""`simcar refine`: closed-loop retraining.

Iteration 0 trains on the given collection (uncompensated runs, split by whole
run). Iteration i >= 1 drives the training roads with model i-1 in the loop
(`runs` per road at TRAIN_SPEED_SCALES, fixed seeds from the training range),
adds those logs to the training pool and retrains from the same seeds. In a
compensated log the measured angle already answers nominal + u, so the target
stays the error the compensator has to cancel: e = nominal - measured +
u(t - D), D the actuator dead time (`simcar.learn.nn.data.target_error`).

Scored per iteration: the held-out prediction scores (the collection's test
runs, uncompensated, which no iteration trains on), the training roads'
closed-loop score (mean over the fixed runs of max|e_y| / baseline +
oscillation / baseline, as the gain rule; lower is better) and the DLC metrics.
Stopping: an iteration is accepted when its training-road score beats the best
so far and none of the fixed training-road runs has a max error more than
NO_WORSE_THAN_PERCENT above the same run with the first model (do no
harm, judged on the training roads); the loop ends after `iterations`, or at
the first iteration after the first not accepted. The model kept (`OUT/model`)
is the last accepted one (none: no OUT/model). The DLC and the evaluation tracks never enter a decision.
Writes OUT/iter_<i>/{model,closed_loop}, iterations.json, iterations.md and
iterations.png.

With an identified actuator (`residual_of`, `simcar refine --residual-of actuator.json`) the loop
retrains the MPC's learned actuator residual instead (simcar.learn.actuator_residual): the logs are
the MPC's own runs, the controller driven is `simcar compare`'s MPC row told that actuator, the
residual acts at gain 1 under its guards, and the baseline is that MPC without it. Its target, the
identified model's error a dead time ahead, depends only on the commands sent and the angle measured,
so a log driven with the residual acting is trained on as it is: the data come from the loop the
residual will be used in, not only from the MPC without it.
"""
from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from simcar.output.table_cells import cell
from simcar.output.json_format import write_json
from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.experiments.collect import DEFAULT_TRACKS, TRAIN_SPEED_SCALES, RunSpec, plan_runs
from simcar.output.figures import new_figure, save_figure
from simcar.runtime.pools import check_workers, worker_pool
from simcar.logs import read_log, write_log
from simcar.output.atomic import atomic_write_text
from simcar.plant.tracks import load_track

MAX_ITERATIONS = 20
NO_WORSE_THAN_PERCENT = 5.0
"""An iteration whose model makes any training-road run's max error worse than this (%) against the
first model's (the compensator) or the MPC's without it (the actuator residual) is not accepted."""
REPORT_TRACK = "dlc"
"""Reported each iteration, never used to decide anything."""


class Learner(Protocol):
    """What the loop retrains: how its runs are configured, what it trains on, how its model enters
    a run, and against which runs a training-road run's harm is judged."""

    name: str   # iterations.json's `learned`
    baseline_label: str   # the run without the model, in the report
    against: str   # what harm is judged against, in words
    what: str   # the model and its baseline, in the report

    def loop_config(self, cfg: SimConfig) -> SimConfig:
        """The config every run of the loop starts from."""

    def columns(self) -> tuple[str, ...]:
        """The log columns the training needs."""

    def train(self, pool: list, **kwargs: Any) -> Any:
        """A model trained on `pool` (an artifact; kwargs: ensemble, seed, max_epochs, progress)."""

    def in_loop(self, run_cfg: SimConfig, model_dir: str | None) -> tuple[SimConfig, Any]:
        """(run config, compensator or None) of a run with the model in the loop (None: without it)."""

    def harm_reference(self, baseline: list, first: list) -> list:
        """The runs' metrics a run is judged against: the runs without the model, or with the first one."""

    def target(self, art: Any) -> str:
        """What the model predicts, in words."""


class LearnedCompensator:
    """What refine retrains by default: the paper's learned compensator on cfg's tracker; a training-road
    run is judged against the same run with the first model (iteration 0), which is already far ahead of
    the uncompensated baseline."""

    name = "compensator"
    baseline_label = "uncompensated"
    against = "the first model"
    what = "the learned compensator (baseline: uncompensated)"

    def loop_config(self, cfg: SimConfig) -> SimConfig:
        return cfg

    def columns(self) -> tuple[str, ...]:
        from simcar.learn.nn.data import ERROR_COLUMNS, FEATURE_PRESETS
        return tuple(FEATURE_PRESETS["default"]) + tuple(ERROR_COLUMNS) + ("compensation",)

    def train(self, pool: list, **kwargs: Any):
        from simcar.learn.nn.train import train_model
        return train_model(pool, "tdnn", None, **kwargs)

    def in_loop(self, run_cfg: SimConfig, model_dir: str | None) -> tuple[SimConfig, Any]:
        from simcar.control.learned_model import build_learned
        return run_cfg, (build_learned(model_dir, run_cfg) if model_dir else None)

    def harm_reference(self, baseline: list, first: list) -> list:
        return first

    def target(self, art) -> str:
        return "nominal - measured + compensation(t - dead time)"


class LearnedResidual:
    """`--residual-of`: the MPC's learned actuator residual on top of the `identified` actuator (simcar
    identify's actuator.json content), acting at gain 1 under its guards; a training-road run is judged
    against the MPC without it, since here the first model is the harmful one."""

    name = "mpc_actuator_residual"
    baseline_label = "the MPC"
    against = "the MPC without it"
    what = "the MPC's learned actuator residual (at gain 1; baseline: the MPC without it)"

    def __init__(self, identified: dict[str, Any]):
        self.identified = identified

    def loop_config(self, cfg: SimConfig) -> SimConfig:
        return mpc_told(cfg, self.identified)

    def columns(self) -> tuple[str, ...]:
        from simcar.learn.actuator_residual import RESIDUAL_FEATURES
        from simcar.learn.nn.train import residual_columns
        return residual_columns(RESIDUAL_FEATURES)

    def train(self, pool: list, **kwargs: Any):
        from simcar.learn.nn.train import train_residual
        return train_residual(pool, self.identified["fit"], **kwargs)

    def in_loop(self, run_cfg: SimConfig, model_dir: str | None) -> tuple[SimConfig, Any]:
        return run_cfg.replace("mpc", actuator_residual_model=model_dir or "", actuator_residual_gain=1.0), None

    def harm_reference(self, baseline: list, first: list) -> list:
        return baseline

    def target(self, art) -> str:
        return f"identified actuator model's error {art.horizon_ticks} ticks ahead"


LEARNERS = {c.name: c for c in (LearnedCompensator, LearnedResidual)}
"""What iterations.json's `learned` names, for its report."""


def closed_loop_run(spec: RunSpec, cfg: SimConfig, model_dir: str | None, out_dir: str | None,
                    learner: Learner) -> dict[str, Any]:
    """One run of `spec` with the learner's model in the loop (model_dir None: without it; cfg: the
    learner's loop config); writes its log to `out_dir` when given. Returns its metrics."""
    from simcar.sim import simulate
    run_cfg, comp = learner.in_loop(cfg.replace("run", seed=spec.seed), model_dir)
    result = simulate(load_track(spec.track), run_cfg, speed_scale=spec.speed_scale, compensator=comp,
                      label="refine", extra_meta={"speed_scale": spec.speed_scale, "split": spec.split,
                                                  "refine_model": model_dir})
    if out_dir is not None:
        write_log(Path(out_dir) / spec.file_name, result.columns, result.meta)
    return dict(result.metrics)


def _map(func, items: list, workers: int) -> list:
    if workers == 1:
        return [func(*a) for a in items]
    with worker_pool(workers) as pool:
        return list(pool.map(func, *zip(*items)))


def road_score(metrics: list[dict[str, Any]], baseline: list[dict[str, Any]]) -> float:
    """Mean over runs of max error / baseline + oscillation / baseline (2.0: no change; inf if a run fails)."""
    scores = [np.inf if m["status"] != "completed" else
              m["max_abs_lateral_error"] / b["max_abs_lateral_error"] + m["steering_oscillation"] / b["steering_oscillation"]
              for m, b in zip(metrics, baseline)]
    return float(np.mean(scores))


def worst_change_percent(metrics: list[dict[str, Any]], reference: list[dict[str, Any]]) -> float:
    """Largest change (%) of a run's max error against the same run in `reference` (inf if one fails)."""
    return float(max(np.inf if m["status"] != "completed" else
                     100.0 * (m["max_abs_lateral_error"] / f["max_abs_lateral_error"] - 1.0)
                     for m, f in zip(metrics, reference)))


def mpc_told(cfg: SimConfig, identified: dict[str, Any]) -> SimConfig:
    """`simcar compare`'s MPC row on cfg's plant (its stored weights), told the `identified` actuator
    (simcar identify's actuator.json)."""
    from simcar.experiments.contenders import reference_configs
    from simcar.learn.actuator_id import mpc_values
    from simcar.learn.actuator_residual import horizon_of
    if horizon_of(identified["fit"]) < 1:
        raise SimcarError("the identified actuator has no whole tick of dead time: the MPC then has no pipeline "
                          "for a learned residual to correct; there is nothing to refine")
    return reference_configs(cfg)[1].replace("mpc", **mpc_values(identified), actuator_residual_model="")


def refine(log_paths: list[str | Path], out_dir: str | Path, iterations: int, cfg: SimConfig, runs: int = 6,
           ensemble: int = 10, epochs: int | None = None, seed: int = 0, workers: int = 1,
           tracks: tuple[str, ...] = DEFAULT_TRACKS, progress: bool = False, early_stop: bool = True,
           residual_of: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run the loop; returns what iterations.json holds. `residual_of`: an identified actuator
    (actuator.json's content): refine the MPC's actuator residual (module docstring)."""
    from simcar.learn.nn.artifact import save_artifact
    from simcar.learn.training_logs import load_logs

    if not 1 <= iterations <= MAX_ITERATIONS:
        raise SimcarError(f"--iterations {iterations} must be between 1 and {MAX_ITERATIONS}")
    if not 1 <= runs <= 100:
        raise SimcarError(f"--runs {runs} must be between 1 and 100")
    check_workers(workers)
    for name in tracks:
        if load_track(name).role == "evaluation":
            raise SimcarError(f"track {name} is an evaluation track; refine drives training roads only")
    out = Path(out_dir)
    learner: Learner = LearnedCompensator() if residual_of is None else LearnedResidual(residual_of)
    cfg = learner.loop_config(cfg)
    pool = load_logs(log_paths, learner.columns())
    if not any(lg.meta.get("split") == "test" for lg in pool):
        raise SimcarError("the logs hold no held-out test run (split 'test'); give a `simcar collect` folder")
    specs = [s for s in plan_runs(list(tracks), runs, seed, 0)]
    baseline = _map(closed_loop_run, [(s, cfg, None, None, learner) for s in specs], workers)
    dlc = load_track(REPORT_TRACK)
    dlc_base = closed_loop_run(RunSpec(REPORT_TRACK, 0, cfg.run.seed, 1.0), cfg, None, None, learner)
    rows: list[dict[str, Any]] = []
    best = (np.inf, -1)
    first: list[dict[str, Any]] = []
    for i in range(iterations + 1):
        t0 = time.perf_counter()
        it_dir = out / f"iter_{i}"
        art = learner.train(pool, ensemble=ensemble, seed=seed, max_epochs=epochs, progress=progress)
        model = save_artifact(art, it_dir / "model", force=True)
        cl_dir = it_dir / "closed_loop"
        cl_dir.mkdir(parents=True, exist_ok=True)
        metrics = _map(closed_loop_run, [(s, cfg, str(model), str(cl_dir), learner) for s in specs], workers)
        score = road_score(metrics, baseline)
        first = first or metrics
        worst = worst_change_percent(metrics, learner.harm_reference(baseline, first))
        d = closed_loop_run(RunSpec(dlc.name, 0, cfg.run.seed, 1.0), cfg, str(model), None, learner)
        test = art.metrics["test"]
        accepted = score < best[0] and worst <= NO_WORSE_THAN_PERCENT
        rows.append({"iteration": i, "train_samples": art.training["n_train"], "logs": len(pool),
                     "heldout_cc": test["all"]["cc"], "heldout_ce": test["all"]["ce"],
                     "heldout_curve_cc": test["curve"]["cc"], "heldout_curve_ce": test["curve"]["ce"],
                     "training_road_score": score, "worst_run_change_percent": worst, "accepted": accepted,
                     "dlc_max_abs_lateral_error": d["max_abs_lateral_error"],
                     "dlc_steering_oscillation": d["steering_oscillation"], "dlc_status": d["status"],
                     "seconds": round(time.perf_counter() - t0, 1)})
        if progress:
            print(f"[refine] iteration {i}: training-road score {score:.3f}, worst run vs {learner.against} "
                  f"{worst:+.1f} %, held-out CC {test['all']['cc']:.3f}, DLC max {d['max_abs_lateral_error']:.4f} m",
                  file=sys.stderr, flush=True)
        if accepted:
            best = (score, i)
        elif early_stop and i > 0:
            break   # not accepted: stop (the first model is where the loop starts, accepted or not)
        if i < iterations:
            pool = pool + [read_log(p) for p in sorted(cl_dir.glob("*.parquet"))]
    final = out / "model"
    if final.exists():
        shutil.rmtree(final)
    kept = best[1] if best[1] >= 0 else None
    if kept is not None:
        shutil.copytree(out / f"iter_{kept}" / "model", final)
    result = {"iterations": rows, "kept_iteration": kept, "runs_per_road": runs, "tracks": list(tracks),
              "speed_scales": list(TRAIN_SPEED_SCALES), "stop_rule": ("accepted while the training-road score beats the best so far and no training-road run's "
                            f"max error is more than {NO_WORSE_THAN_PERCENT:g} % above {learner.against}'s"),
              "worst_run_against": learner.against,
              "dlc_baseline": {k: dlc_base[k] for k in ("max_abs_lateral_error", "steering_oscillation")},
              "learned": learner.name, "target": learner.target(art)}
    write_json(out / "iterations.json", result)
    atomic_write_text(out / "iterations.md", iterations_markdown(result))
    plot_iterations(result, out / "iterations.png")
    return result


def iterations_markdown(result: dict[str, Any]) -> str:
    b = result["dlc_baseline"]
    learner = LEARNERS[result.get("learned", LearnedCompensator.name)]
    lines = ["# Closed-loop retraining", "",
             f"Each iteration drives the training roads ({', '.join(result['tracks'])}, {result['runs_per_road']} "
             f"runs each) with the previous model in the loop, {learner.what}, adds those logs and retrains. Held-out: the "
             "collection's test runs (without it). Training-road score: mean of max error / baseline + "
             "oscillation / baseline (2.0 = no change); worst run: the largest change of a training-road run's "
             f"max error against {result['worst_run_against']}. An iteration is accepted when it beats the best score and no "
             f"run is more than {NO_WORSE_THAN_PERCENT:g} % worse; after the first, the first one not accepted stops the loop. DLC: reported only "
             f"({learner.baseline_label}: max {b['max_abs_lateral_error']:.4f} m, oscillation {b['steering_oscillation']:.3f} "
             f"rad/s). Kept: {'none' if result['kept_iteration'] is None else 'iteration %d' % result['kept_iteration']}.", "",
             "| iteration | logs | train samples | held-out CC | CE | curve CC | curve CE | training-road score | "
             "worst run | accepted | DLC max error (m) | DLC oscillation (rad/s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["iterations"]:
        lines.append(f"| {r['iteration']} | {r['logs']} | {r['train_samples']} | {cell(r['heldout_cc'])} | "
                     f"{cell(r['heldout_ce'])} | {cell(r['heldout_curve_cc'])} | {cell(r['heldout_curve_ce'])} | "
                     f"{r['training_road_score']:.3f} | {r['worst_run_change_percent']:+.1f} % | "
                     f"{'yes' if r['accepted'] else 'no'} | {r['dlc_max_abs_lateral_error']:.4f} | "
                     f"{r['dlc_steering_oscillation']:.3f} |")
    return "\n".join(lines + [""])


def plot_iterations(result: dict[str, Any], path: Path) -> None:
    rows = result["iterations"]
    it = [r["iteration"] for r in rows]
    fig = new_figure(10, 3.4)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    ax1.plot(it, [r["heldout_cc"] for r in rows], "o-", label="CC")
    ax1.plot(it, [r["heldout_ce"] for r in rows], "s-", label="CE")
    ax1.set(title="held-out prediction", xlabel="iteration")
    ax1.legend()
    ax2.plot(it, [r["training_road_score"] for r in rows], "o-")
    ax2.set(title="training-road score (stop rule)", xlabel="iteration")
    ax3.plot(it, [r["dlc_max_abs_lateral_error"] for r in rows], "o-", label="max error (m)")
    ax3.plot(it, [r["dlc_steering_oscillation"] for r in rows], "s-", label="oscillation (rad/s)")
    ax3.set(title="DLC (reported only)", xlabel="iteration")
    ax3.legend()
    save_figure(fig, path)


def main(args) -> int:
    from simcar.experiments.run_options import config_from_args
    cfg = config_from_args(args.config, args.seed, sensors=args.sensors)
    residual_of = None
    if args.residual_of:
        from simcar.learn.actuator_id import read_identified
        residual_of = read_identified(args.residual_of, "--residual-of")
    if args.ensemble < 1:
        raise SimcarError(f"--ensemble {args.ensemble} must be at least 1")
    if args.epochs is not None and args.epochs < 1:
        raise SimcarError(f"--epochs {args.epochs} must be at least 1")
    out = Path(args.out)
    if out.exists() and not args.force:
        raise SimcarError(f"{out} already exists; pass --force to replace it or choose another --out")
    result = refine(args.logs, out, args.iterations, cfg, args.runs, args.ensemble, args.epochs, args.seed,
                    args.workers, tuple(args.tracks or DEFAULT_TRACKS), progress=True, early_stop=not args.no_early_stop,
                    residual_of=residual_of)
    print(iterations_markdown(result))
    kept = "model/" if result["kept_iteration"] is not None else "no model/ (no iteration was accepted)"
    print(f"wrote {out / 'iterations.md'}, iterations.json, iterations.png, {kept}", file=sys.stderr)
    return 0
