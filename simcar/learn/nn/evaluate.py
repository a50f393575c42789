"""`simcar evaluate`: score a model on logs, or rebuild the paper's Table II and Figs 8-9.

`simcar evaluate MODEL LOGS...` scores one-step predictions (and NARX free run)
with CC, CE, RMSE and fit %: a log the model never saw, or one of its held-out
test runs, is scored whole; its training and validation runs are not scored
(a model trained on one or two logs: their held-out test blocks).

`simcar evaluate --table2 LOGS...` trains TDNN, NARX, BP and LSTM ensembles on
the paper's features (and a TDNN on the `default` preset) for the straight and
curve cases with 5989 and 425 training samples (capped by what the logs hold;
the count used is reported) and scores each on its case's test samples, with
the paper's values beside ours.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from simcar.output.table_cells import cell
from simcar.output.json_format import dumps, write_json
from simcar.errors import SimcarError
from simcar.runtime.pools import check_workers
from simcar.logs import Log
from simcar.output.atomic import atomic_write_text
from simcar.learn.training_logs import common_period_s, load_logs, log_fingerprint
from simcar.learn.nn.artifact import ModelArtifact, check_compatible, load_artifact
from simcar.learn.nn.data import ERROR_COLUMNS, FEATURE_PRESETS, Windows, log_windows
from simcar.learn.nn.spec import LINEAR_ARCHS
from simcar.learn.nn.scoring import case_score_lines, free_run_scores, strip_arrays, test_spans, window_scores

TABLE2_CASES: tuple[str, ...] = ("straight", "curve")
TABLE2_SIZES: tuple[int, ...] = (5989, 425)
TABLE2_ARCHS: tuple[str, ...] = ("tdnn", "narx", "bp", "lstm", "linear", "arx")
TABLE2_EPOCHS: dict[str, int] = {"tdnn": 100, "narx": 100, "bp": 100, "lstm": 3, "linear": 0, "arx": 0}
"""Table II trains 16 ensembles and 8 ridge regressions; the LSTM gets few epochs to keep the whole table to
minutes (the linear models have none: closed form)."""
PAPER_TABLE2: dict[tuple[str, int, str], tuple[float, float]] = {
    ("straight", 5989, "tdnn"): (0.895, 0.874), ("straight", 5989, "narx"): (0.924, 0.901),
    ("straight", 425, "tdnn"): (0.791, 0.836), ("straight", 425, "narx"): (0.889, 0.921),
    ("curve", 5989, "tdnn"): (0.981, 0.961), ("curve", 5989, "narx"): (0.921, 0.912),
    ("curve", 425, "tdnn"): (0.872, 0.851), ("curve", 425, "narx"): (0.893, 0.901),
}
"""(case, samples, network) -> (CC, CE), paper Table II."""


# ------------------------------------------------------------ one model
def training_parts(art: ModelArtifact, logs: list[Log]) -> list[str]:
    """Each log's part in the model's training (same data fingerprint): `train`, `val`, `test`,
    `block` (a log cut into time blocks) or `unseen`."""
    cols = art.training.get("fingerprint_columns") or list(("t",) + art.features + ERROR_COLUMNS)
    legacy = "split_by" not in art.training   # models from before the split by run: blocks of every log
    known = {entry.get("fingerprint"): "block" if legacy else entry.get("split", "block")
             for entry in art.training.get("logs", [])}
    return [known.get(log_fingerprint(lg, cols), "unseen") for lg in logs]


def evaluate_model(art: ModelArtifact, logs: list[Log]) -> dict[str, Any]:
    """Scores of `art` on `logs`: whole unseen logs and held-out test runs (test blocks of block-split logs)."""
    check_compatible(art, common_period_s(logs), set.intersection(*(set(lg.columns) for lg in logs)))
    parts = training_parts(art, logs)
    spans = test_spans(logs, parts, art.training.get("case", "all"))
    windows = Windows.concat([log_windows(lg, art.features, art.spec.taps, art.spec.error_taps,
                                          art.horizon_ticks, a, b, i) for i, (lg, (a, b)) in enumerate(zip(logs, spans))])
    if len(windows) < 2:
        raise SimcarError("the logs leave fewer than 2 samples to score (the model's training and validation "
                          "runs are not scored); pass held-out or new logs")
    result = {"one_step": window_scores(art, windows)}
    if art.spec.error_taps:
        result["free_run"] = free_run_scores(art, logs, spans)
    result["logs"] = [{"name": lg.path.name if lg.path else "", "seen_in_training": p != "unseen", "part": p,
                       "scored_rows": [a, b]} for lg, p, (a, b) in zip(logs, parts, spans)]
    return result


def model_json(art: ModelArtifact, result: dict[str, Any]) -> dict[str, Any]:
    """The one JSON object of `simcar evaluate MODEL LOGS --json`."""
    one = strip_arrays(result["one_step"])
    out = {**{k: one["all"][k] for k in ("cc", "ce", "rmse", "fit", "n")},
           "arch": art.spec.arch, "features": list(art.features), "horizon_ticks": art.horizon_ticks,
           "cases": one, "logs": result["logs"]}
    if "free_run" in result:
        out["free_run"] = strip_arrays(result["free_run"])
    return out


def _plot_predictions(panels: list[tuple[str, np.ndarray, np.ndarray]], path: Path, title: str) -> None:
    """Fig 8: measured and predicted e(t + tau) over the scored samples, one panel per network."""
    from simcar.output.figures import new_figure, save_figure
    fig = new_figure(10, 2.2 * len(panels) + 0.6)
    axes = fig.subplots(len(panels), 1, squeeze=False)[:, 0]
    for ax, (label, y, y_hat) in zip(axes, panels):
        ax.plot(y, lw=1.0, label="measured")
        ax.plot(y_hat, lw=1.0, label="predicted")
        ax.set(ylabel="e(t+tau) (rad)", title=label)
        ax.legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("test sample (time order)")
    fig.suptitle(title)
    save_figure(fig, path)


def _plot_scatter(panels: list[tuple[str, np.ndarray, np.ndarray]], path: Path, title: str) -> None:
    """Fig 9: predicted against measured, one panel per network."""
    from simcar.output.figures import new_figure, save_figure
    fig = new_figure(3.2 * len(panels), 3.6)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, (label, y, y_hat) in zip(axes, panels):
        lim = float(np.max(np.abs(np.concatenate([y, y_hat])))) if len(y) else 1.0
        ax.scatter(y, y_hat, s=4, alpha=0.5)
        ax.plot([-lim, lim], [-lim, lim], color="grey", lw=0.8)
        ax.set(xlabel="measured (rad)", ylabel="predicted (rad)", title=label, aspect="equal")
    fig.suptitle(title)
    save_figure(fig, path)


# ------------------------------------------------------------ Table II
def _table2_networks(logs: list[Log], archs: tuple[str, ...] = TABLE2_ARCHS) -> list[tuple[str, str]]:
    """(architecture, feature preset) per Table II row: the paper's networks (`archs`) on its features,
    plus our TDNN on the `default` preset when the logs hold those columns."""
    nets = [(arch, "paper") for arch in archs]
    if all(f in lg.columns for lg in logs for f in FEATURE_PRESETS["default"]):
        nets += [(arch, "default") for arch in ("tdnn", "linear") if arch in archs or arch == "tdnn"]
    return nets


def table2(logs: list[Log], ensemble: int = 10, seed: int = 0, epochs: int | None = None,
           out_dir: str | Path | None = None, progress: bool = False,
           archs: tuple[str, ...] = TABLE2_ARCHS, workers: int = 1) -> dict[str, Any]:
    """Train and score every Table II cell of the networks `archs` (default: BP, TDNN, NARX, LSTM),
    on `workers` processes (the same rows on any number; `seconds` are each cell's own training);
    with `out_dir`, write table2.md/json and Figs 8-9."""
    from simcar.learn.analysis import default_horizon_ticks
    from simcar.learn.nn.train import train_models
    horizon = default_horizon_ticks(logs)
    cells = [(case, size, arch, preset) for case in TABLE2_CASES for size in TABLE2_SIZES
             for arch, preset in _table2_networks(logs, archs)]
    jobs = [dict(arch=arch, features=[preset], horizon=horizon, ensemble=ensemble, seed=seed,
                 max_epochs=epochs or TABLE2_EPOCHS[arch], case=case, max_train_samples=size,
                 progress=progress and workers <= 1) for case, size, arch, preset in cells]
    t_start = time.perf_counter()
    rows, panels = [], []
    for (case, size, arch, preset), (art, seconds) in zip(cells, train_models(logs, jobs, workers)):
        test = art.metrics["test"][case]
        paper = PAPER_TABLE2.get((case, size, arch)) if preset == "paper" else None
        row = {"case": case, "samples": size, "n_train": art.training["n_train"],
               "n_test": test["n"], "network": arch, "features": preset, "cc": test["cc"],
               "ce": test["ce"], "rmse": test["rmse"], "fit": test["fit"],
               "epochs_run": art.training["epochs_run"],
               "paper_cc": paper[0] if paper else None, "paper_ce": paper[1] if paper else None,
               "seconds": round(seconds, 2)}
        if "test_free_run" in art.metrics:
            free = art.metrics["test_free_run"][case]
            row.update(free_run_cc=free["cc"], free_run_ce=free["ce"])
        rows.append(row)
        if case == "curve" and size == TABLE2_SIZES[0] and out_dir is not None:
            label = f"{arch.upper()} ({preset} features)  CC {cell(row['cc'])}  CE {cell(row['ce'])}"
            panels.append((label, *_case_predictions(art, logs, case)))
    from simcar.learn.nn.data import run_splits, split_summary
    splits, by = run_splits(logs)
    summary = split_summary(logs, splits)
    note = (f"{len(summary['train'])} training, {len(summary['val'])} validation, {len(summary['test'])} test runs"
            + ("; test seeds and speed scales disjoint from the others"
               if summary.get("test_seeds_disjoint") and summary.get("test_speed_scales_disjoint") else "")
            if by == "run" else "one or two logs: 70/15/15 time blocks")
    result = {"horizon_ticks": horizon, "split_note": note, "presets": {k: list(v) for k, v in FEATURE_PRESETS.items()},
              "ensemble": ensemble, "seed": seed, "epochs": {a: epochs or TABLE2_EPOCHS[a] for a in TABLE2_ARCHS},
              "rows": rows, "seconds": round(time.perf_counter() - t_start, 1)}
    if out_dir is not None:
        out = Path(out_dir)
        title = f"curve case, {TABLE2_SIZES[0]}-sample setting, test blocks, {ensemble}-member ensembles"
        _plot_predictions(panels, out / "fig8_predictions.png", "Fig 8: " + title)
        _plot_scatter(panels, out / "fig9_scatter.png", "Fig 9: " + title)
        atomic_write_text(out / "table2.md", table2_markdown(result))
        write_json(out / "table2.json", result)
    return result


def _case_predictions(art: ModelArtifact, logs: list[Log], case: str) -> tuple[np.ndarray, np.ndarray]:
    from simcar.learn.nn.data import split_windows
    test = split_windows(logs, art.features, art.spec.taps, art.spec.error_taps, art.horizon_ticks, case)["test"]
    scored = window_scores(art, test)
    return scored["y"], scored["y_hat"]


DIVERGED_CE = 1e3
"""A free run whose CE is below minus this has diverged (its fed-back predictions grew without bound)."""


def table2_markdown(result: dict[str, Any]) -> str:
    presets = result["presets"]
    lines = ["# Table II: predicting e(t + tau) on the straight and curve cases", "",
             f"Horizon {result['horizon_ticks']} ticks; {result['ensemble']}-member ensembles averaged; "
             f"split by whole run ({result.get('split_note', '')}); scored on the case's samples of the "
             "held-out test runs. `samples` is the paper's training-set size, `n_train` what the training "
             "runs held for it. Maximum epochs " + ", ".join(f"{a.upper()} {n}" for a, n in result["epochs"].items()
                                              if a not in LINEAR_ARCHS) +
             " (the LSTM's few epochs keep the table to minutes); LINEAR and ARX are ridge regressions on the "
             "TDNN's and the NARX's inputs, in closed form, their penalty chosen on the validation runs. "
             f"`paper` features: {', '.join(presets['paper'])}; `default`: {', '.join(presets['default'])}. "
             f"Total {result['seconds']} s.", "",
             "| case | samples | n_train | n_test | network | features | CC | CE | RMSE (rad) | paper CC | paper CE |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['case']} | {r['samples']} | {r['n_train']} | {r['n_test']} | {r['network'].upper()} | "
                     f"{r['features']} | {cell(r['cc'])} | {cell(r['ce'])} | {cell(r['rmse'])} | {cell(r['paper_cc'])} | "
                     f"{cell(r['paper_ce'])} |")
    free = [r for r in result["rows"] if "free_run_cc" in r]
    if free:
        lines += ["", "NARX and ARX in free run (their own predictions fed back instead of measured errors; "
                  f"'diverges': CE below {-DIVERGED_CE:g}):", "",
                  "| case | samples | network | CC | CE |", "|---|---|---|---|---|"]
        lines += [f"| {r['case']} | {r['samples']} | {r['network'].upper()} | {cell(r['free_run_cc'])} | "
                  f"{'diverges' if r['free_run_ce'] < -DIVERGED_CE else cell(r['free_run_ce'])} |" for r in free]
    lines += ["", "Figures: fig8_predictions.png (time), fig9_scatter.png (scatter), curve case.", ""]
    return "\n".join(lines)


def learning_markdown(report: dict[str, Any]) -> str:
    """The size curve and the ceiling as text."""
    h = report["heldout_scores"]
    lines = [f"held-out run {report['heldout_run']}: CC {cell(h['cc'])}, CE {cell(h['ce'])}", "",
             "| training samples | CC | CE | curve CC | curve CE |", "|---|---|---|---|---|"]
    lines += [f"| {r['samples']} | {cell(r['cc'])} | {cell(r['ce'])} | {cell(r['curve_cc'])} | {cell(r['curve_ce'])} |"
              for r in report["size_curve"]]
    for case, c in report["ceiling"].items():
        lines.append(f"\nceiling ({case}, held-out runs): CC <= {c['cc']:.3f}, CE <= {c['ce']:.3f} "
                     f"(unpredictable random part {c['random_std_rad']:.4f} rad)")
    return "\n".join(lines)


# ------------------------------------------------------------ command line
def main(args) -> int:
    if args.ensemble < 1:
        raise SimcarError(f"--ensemble {args.ensemble} must be at least 1")
    if args.epochs is not None and args.epochs < 1:
        raise SimcarError(f"--epochs {args.epochs} must be at least 1")
    check_workers(args.workers)
    if args.table2:
        logs = load_logs(args.items, FEATURE_PRESETS["paper"] + ERROR_COLUMNS + ("steering_wheel_angle_cmd",))
        result = table2(logs, args.ensemble, args.seed, args.epochs, args.out, progress=not args.json,
                        workers=args.workers)
        if args.json:
            print(dumps(result, digits=None))
        else:
            print(table2_markdown(result))
            print(f"wrote {Path(args.out) / 'table2.md'}, table2.json, fig8_predictions.png, fig9_scatter.png")
        return 0
    if len(args.items) < 2:
        raise SimcarError("give a model directory and at least one log: simcar evaluate MODEL LOGS...")
    art = load_artifact(args.items[0])
    logs = load_logs(args.items[1:], ("t",) + art.features + ERROR_COLUMNS)
    if args.learning:
        from simcar.learn.nn.learning import learning_report
        report = learning_report(art, logs, args.out, workers=args.workers)
        write_json(Path(args.out) / "learning.json", report)
        print(dumps(report, digits=None) if args.json else learning_markdown(report))
        return 0
    result = evaluate_model(art, logs)
    summary = model_json(art, result)
    out = Path(args.out)
    one = result["one_step"]
    panels = [("one step", one["y"], one["y_hat"])]
    if "free_run" in result:
        panels.append(("free run", result["free_run"]["y"], result["free_run"]["y_hat"]))
    title = f"{art.spec.arch.upper()} x{art.ensemble_size}, {args.items[0]}"
    _plot_predictions(panels, out / "predictions.png", title)
    _plot_scatter(panels, out / "scatter.png", title)
    write_json(out / "evaluate.json", summary)
    if args.json:
        print(dumps(summary, digits=None))
    else:
        parts = [entry["part"] for entry in result["logs"]]
        print(f"{art.spec.arch} x{art.ensemble_size} on {len(logs)} logs: {parts.count('unseen')} unseen and "
              f"{parts.count('test')} held-out test runs scored whole, {parts.count('block')} on their test block, "
              f"{parts.count('train') + parts.count('val')} training/validation runs skipped")
        for name, block in [("one step", summary["cases"])] + ([("free run", summary["free_run"])]
                                                              if "free_run" in summary else []):
            print("\n".join(case_score_lines(name, block)))
        print(f"wrote {out / 'evaluate.json'}, predictions.png, scatter.png")
    return 0

