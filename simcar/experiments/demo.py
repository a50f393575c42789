"""`simcar demo`: the paper's whole story in one command, into runs/demo/.

Stages: collect -> analyze -> train (default TDNN and the paper-faithful one, side by side) ->
learning figures -> Table II -> compare on the DLC -> evaluation roads ->
render the comparison video -> report. Work
happens in a sibling temporary folder that replaces the previous demo only
once everything is complete. `--fast` runs a reduced version.
"""
from __future__ import annotations

import platform
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simcar import __version__
from simcar.output.json_format import write_json
from simcar.experiments.collect import DEFAULT_MINUTES, DEFAULT_TRACKS, collect, runs_for_minutes
from simcar.experiments.compare import LABELS, RUNS, markdown_table, write_comparison
from simcar.experiments.contenders import ComparisonSpec, run_seeds
from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.logs import find_logs, read_log
from simcar.experiments.report import write_report
from simcar.plant.tracks import load_track


DEMO_TITLE = f"dlc, 30 km/h, dead time {SimConfig().actuator.dead_time_s:g} s + EPS"
"""The demo's comparison: the built-in DLC at its own 30 km/h with the default plant."""
DEMO_TABLE2_ARCHS = ("tdnn", "narx", "linear", "arx")
"""Table II networks in the demo, the paper's own (with our TDNN on the default features beside them);
the BP and LSTM rows of Figs 8-9 run with `simcar evaluate --table2`."""


@dataclass(frozen=True)
class DemoPlan:
    """How much of each stage the demo runs."""

    runs_per_track: int | None    # collection runs per training road (None: the default collection's)
    test_runs_per_track: int
    ensemble: int
    max_epochs: int | None        # None: the architecture's default (early stopping)
    learning_sizes: tuple[int, ...]   # training-set sizes of the size curve (samples)
    table2: bool
    seeds: tuple[int, ...]        # the comparison's noise seeds (the headline is their median)
    compare_runs: tuple[str, ...]
    video_size: tuple[int, int]   # one panel's (width, height) in pixels


FULL = DemoPlan(None, 2, 10, None, (250, 1000, 4000, 16000), True, (0, 1, 2, 3, 4), RUNS, (854, 480))
"""The full demo. Its video's panels are 854x480 (the rendering is most of the demo's time on a CPU;
`simcar render LOGS --size 1280x720` redraws it larger)."""
FAST = DemoPlan(3, 1, 3, 30, (250, 1000), False, (0, 1, 2),
                ("no_delay", "baseline", "retuned", "learned", "learned_arx", "model_based", "mpc"), (480, 270))
"""`--fast`: every stage, smaller (a smoke test of the whole story, not its figures)."""


class Stages:
    """Times each stage and prints a line when it starts and ends."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def run(self, name: str, func, *args, **kwargs):
        print(f"[demo] {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        result = func(*args, **kwargs)
        self.seconds[name] = round(time.perf_counter() - t0, 2)
        print(f"[demo] {name} done in {self.seconds[name]:.1f} s", file=sys.stderr, flush=True)
        return result


def _train_both(logs, ensemble, epochs, work: Path):
    """The default TDNN (into work/model), the paper-faithful one (work/model_paper), side by side on two
    processes, and the linear ARX (work/model_arx, closed form); returns the default one."""
    from simcar.learn.nn.artifact import save_artifact
    from simcar.learn.nn.train import train_model, train_models
    jobs = [dict(arch="tdnn", features=features, ensemble=ensemble, max_epochs=epochs)
            for features in (None, ("paper",))]
    (art, _), (paper, _) = train_models(logs, jobs, workers=2)
    save_artifact(art, work / "model", force=True)
    save_artifact(paper, work / "model_paper", force=True)
    save_artifact(train_model(logs, "arx"), work / "model_arx", force=True)
    return art


def run_demo(out_dir: str | Path, fast: bool = False, video: bool = True, seed: int = 0,
             force: bool = True) -> dict[str, Any]:
    """The demo into `out_dir`, built in a hidden folder beside it that replaces it only once complete."""
    final = Path(out_dir)
    if final.exists() and not final.is_dir():
        raise SimcarError(f"--out {final} is a file; give a folder")
    if final.exists() and any(final.iterdir()) and not force:
        raise SimcarError(f"--out {final} exists; pass --force to replace it or choose another --out")
    work = final.parent / f".{final.name}.incomplete"
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    try:
        summary, seconds = _build_demo(work, fast, video, seed)
    except BaseException:   # an interrupt or an error leaves no half-built folder behind
        shutil.rmtree(work, ignore_errors=True)
        raise
    if final.exists():
        old = final.parent / f".{final.name}.old"
        shutil.rmtree(old, ignore_errors=True)
        final.rename(old)
        work.rename(final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        work.rename(final)
    return {"summary": summary, "timings": seconds, "out": str(final)}


def _build_demo(work: Path, fast: bool, video: bool, seed: int) -> tuple[dict[str, Any], dict[str, float]]:
    """Every stage of the demo into `work`; returns the comparison's summary and the stage timings (s)."""
    from simcar.learn.analysis import analyze, headline, summary_markdown
    from simcar.learn.nn.evaluate import table2, table2_markdown
    from simcar.experiments.roads import check_roads, roads_markdown, write_roads
    from simcar.learn.nn.learning import learning_report
    cfg = SimConfig().replace("run", seed=seed)
    plan = FAST if fast else FULL
    runs_per_track = plan.runs_per_track or runs_for_minutes(list(DEFAULT_TRACKS), DEFAULT_MINUTES,
                                                             cfg.control.control_period_s)
    ensemble, epochs = plan.ensemble, plan.max_epochs
    st = Stages()
    manifest = st.run("collect", collect, work / "collect", list(DEFAULT_TRACKS), runs_per_track, cfg, workers=2,
                      test_runs_per_track=plan.test_runs_per_track)
    logs = [read_log(p) for p in find_logs([work / "collect"])]
    analysis = st.run("analyze", analyze, logs, work / "analyze")
    art = st.run("train", _train_both, logs, ensemble, epochs, work)
    learning = st.run("learning", learning_report, art, logs, work / "learning", plan.learning_sizes, workers=2)
    write_json(work / "learning" / "learning.json", learning)
    # the paper's Table II compares TDNN and NARX; `simcar evaluate --table2` adds BP and the LSTM
    # (the LSTM alone about 210 s on a 2-core AMD EPYC)
    t2 = None if not plan.table2 else st.run("table2", table2, logs, ensemble=10, out_dir=work / "table2",
                                             archs=DEMO_TABLE2_ARCHS, workers=2)
    track = load_track("dlc")
    seeds = list(plan.seeds)
    spec = ComparisonSpec(str(work / "model"), (*plan.compare_runs, "learned_paper"),
                          arx_model_dir=str(work / "model_arx"), paper_model_dir=str(work / "model_paper"))
    per_seed = st.run("compare", run_seeds, track, cfg, spec, seeds, 2)
    roads = st.run("roads", check_roads, work / "model", cfg, workers=2)
    write_roads(roads, work / "roads")
    cmp_dir = work / "compare"
    summary = write_comparison(per_seed, track, cmp_dir, DEMO_TITLE,
                               {"track": "dlc", "speed_kmh": None, "dead_time_s": cfg.actuator.dead_time_s})
    video_path = None
    if video:
        from simcar.render.replay import render_logs
        video_path = work / "dlc_compare.mp4"
        size = plan.video_size
        st.run("render", render_logs, [cmp_dir / "baseline.parquet", cmp_dir / "learned.parquet"], video_path,
               size=size, labels=[LABELS["baseline"], LABELS["learned"]],
               ghost_paths=[cmp_dir / "no_delay.parquet"])
    write_json(work / "timings.json", {"stages_s": st.seconds, "fast": fast,
                                       "total_s": round(sum(st.seconds.values()), 1)})
    md = _report_markdown(analysis, summary, t2, st.seconds, cfg, fast, video_path is not None,
                          summary_markdown(analysis), table2_markdown(t2) if t2 else None, headline(analysis))
    md += _learning_markdown(manifest, art, learning, roads_markdown(roads))
    write_report(work, md, "simcar reproduction report")
    return summary, st.seconds


def _report_markdown(analysis, summary, t2, seconds, cfg, fast, has_video, analysis_md, table2_md, head) -> str:
    medians = summary["median"]
    paper_row = medians["learned_paper"]
    ch = {k: v["median"] for k, v in paper_row.get("change_percent", {}).items()}
    lines = ["# simcar: reproduction report", "",
             f"simcar {__version__}, Python {platform.python_version()}, {platform.machine()}; "
             f"{'reduced (--fast) run' if fast else 'full run'}; seed {cfg.run.seed}; total "
             f"{sum(seconds.values()):.0f} s. Rerun with `simcar demo{' --fast' if fast else ''}`.", "",
             "## DLC comparison (paper section IV.B, Figs 11-12)", "",
             markdown_table(medians, DEMO_TITLE, list((FAST if fast else FULL).seeds)),
             f"Paper-faithful variant (features steering-wheel angle, torque, vx; TDNN 8-6; eq. (5)), medians: "
             f"max error {paper_row['max_abs_lateral_error']['median']:.3f} m "
             f"({ch.get('max_abs_lateral_error', float('nan')):+.1f} %), oscillation "
             f"{paper_row['steering_oscillation']['median']:.3f} rad/s "
             f"({ch.get('steering_oscillation', float('nan')):+.1f} %), completed {paper_row['completed']}/"
             f"{paper_row['runs']}.", "",
             "![Fig 11](compare/fig11_path.png)", "", "![Fig 12](compare/fig12_steering.png)", ""]
    if has_video:
        lines += ["Video: [dlc_compare.mp4](dlc_compare.mp4) (delayed baseline and learned compensator, side by side).",
                  "", "![DLC comparison video](dlc_compare.mp4)", ""]
    lines += ["## Data analysis (paper section III.B: Table I, Figs 6-7)", "",
              f"tau_hat = {head['tau_hat']} s (paper 0.2 s), delay share {100 * head['delay_share']:.1f} % "
              f"(paper 71.3 %).", "", _demote(analysis_md), "",
              "![Fig 6](analyze/fig6_steering.png)", "", "![Fig 7](analyze/fig7_delay.png)", ""]
    if table2_md:
        lines += ["## Error prediction (paper section IV.A: Table II, Figs 8-9)", "", _demote(table2_md), "",
                  "![Fig 8](table2/fig8_predictions.png)", "", "![Fig 9](table2/fig9_scatter.png)", ""]
    lines += ["## Stage timings", "", "| stage | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in seconds.items()]
    lines += ["", "## Config", "", f"Built-in defaults (`simcar/config.py`); tyres \"{cfg.vehicle.tyre_model}\", "
              f"actuator \"{cfg.actuator.model}\" with dead time "
              f"{cfg.actuator.dead_time_s} s, lag {cfg.actuator.lag_tau_s} s, rate limit "
              f"{cfg.actuator.rate_limit_rad_s} rad/s; compensator kp {cfg.compensator.kp}, ki {cfg.compensator.ki}, "
              f"kd {cfg.compensator.kd}, threshold {cfg.compensator.yaw_rate_threshold_rad_s:.4f} rad/s.", ""]
    return "\n".join(lines)


def _learning_markdown(manifest, art, learning, roads_md: str) -> str:
    """Report sections: what the test set is, held-out scores, learning figures, evaluation roads."""
    from simcar.learn.nn.evaluate import learning_markdown
    rows, t, test = manifest["rows_by_split"], art.training, art.metrics["test"]
    split = t["split"]
    lines = ["## Held-out evaluation", "",
             f"Collection: {len(manifest['runs'])} runs, {manifest['total_rows']} samples in {manifest['seconds']:.1f} s "
             f"(train {rows['train']}, validation {rows['val']}, test {rows['test']}). The test set is whole runs "
             "that no training or validation run resembles in seed or speed: held-out test runs at speed scales "
             "0.85 and 1.25 with seeds 500-999 (training and validation: scales 0.7-1.4 without those, seeds "
             f"0-499); disjoint seeds {split.get('test_seeds_disjoint')}, disjoint speed scales "
             f"{split.get('test_speed_scales_disjoint')}.", "",
             "| case | n | CC | CE | RMSE (rad) |", "|---|---|---|---|---|"]
    lines += [f"| {c} | {test[c]['n']} | {test[c]['cc']:.3f} | {test[c]['ce']:.3f} | {test[c]['rmse']:.4f} |"
              for c in ("all", "straight", "curve") if test[c]["cc"] is not None]
    lines += ["", _demote(learning_markdown(learning)), "",
              "![learning curve](learning/learning_curve.png)", "", "![held-out run](learning/heldout_prediction.png)",
              "", "![size curve](learning/size_curve.png)", "",
              "## Evaluation roads (do no harm)", "", roads_md, ""]
    return "\n".join(lines)


def _demote(md: str) -> str:
    """Headings of an embedded section one level down."""
    return "\n".join("#" + line if line.startswith("#") else line for line in md.splitlines())


def main(args) -> int:
    try:
        result = run_demo(args.out, fast=args.fast, video=not args.no_video, force=args.force)
    except KeyboardInterrupt:
        print(f"simcar demo: interrupted; the previous {args.out} (if any) is untouched", file=sys.stderr)
        return 130
    print(markdown_table(result["summary"]["median"], DEMO_TITLE, list((FAST if args.fast else FULL).seeds)))
    print(f"report: {result['out']}/report.md and report.html", file=sys.stderr)
    return 0
