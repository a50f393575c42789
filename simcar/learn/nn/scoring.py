"""How well a model predicts e(t + tau): CC, CE, RMSE and fit % on a block of
samples, overall and split into straight and curve targets; NARX also in free
run (its past errors replaced by its own predictions). NumPy only."""
from __future__ import annotations

from typing import Any

import numpy as np

from simcar.logs import Log, finite_or_none
from simcar.metrics import prediction_scores
from simcar.learn.nn.artifact import ModelArtifact
from simcar.learn.nn.data import CASES, CURVE_THRESHOLD_RAD, NOMINAL, Windows, case_mask, log_block_bounds, target_error
from simcar.learn.nn.infer import narx_free_run, predict_windows


def scores(y: np.ndarray, y_hat: np.ndarray) -> dict[str, Any]:
    """CC, CE, RMSE (rad), fit % and the sample count; None where undefined."""
    if len(y) < 2:
        return {"n": int(len(y)), "cc": None, "ce": None, "rmse": None, "fit": None}
    return {"n": int(len(y)), **{k: finite_or_none(v) for k, v in prediction_scores(y, y_hat).items()}}


def window_scores(art: ModelArtifact, windows: Windows) -> dict[str, Any]:
    """One-step scores per case, plus the predictions (for figures)."""
    y_hat = predict_windows(art, windows)
    out: dict[str, Any] = {c: scores(windows.y[m], y_hat[m]) for c in CASES
                           for m in [case_mask(windows.curve, c)]}
    out["y"], out["y_hat"] = windows.y, y_hat
    return out


def free_run_scores(art: ModelArtifact, logs: list[Log], spans: list[tuple[int, int]]) -> dict[str, Any]:
    """NARX free-run scores per case over row ranges [start, stop), one per log."""
    ys, preds, curves = [], [], []
    for log, (start, stop) in zip(logs, spans):
        rows, y_hat = narx_free_run(art, log, start, stop)
        target_rows = rows + art.horizon_ticks
        ys.append(target_error(log, art.horizon_ticks)[target_rows])
        preds.append(y_hat)
        curves.append(np.abs(log.columns[NOMINAL][target_rows]) > CURVE_THRESHOLD_RAD)
    y, y_hat, curve = np.concatenate(ys), np.concatenate(preds), np.concatenate(curves)
    out: dict[str, Any] = {c: scores(y[m], y_hat[m]) for c in CASES for m in [case_mask(curve, c)]}
    out["y"], out["y_hat"] = y, y_hat
    return out


def test_spans(logs: list[Log], splits: list[str], case: str = "all") -> list[tuple[int, int]]:
    """Rows scored per log, from its part in training: `block` its test block (of `case`'s split),
    `test` or `unseen` the whole log, `train` / `val` nothing."""
    return [log_block_bounds(lg, case)["test"] if sp == "block" else (0, len(lg)) if sp in ("test", "unseen")
            else (0, 0) for lg, sp in zip(logs, splits)]


def strip_arrays(result: dict[str, Any]) -> dict[str, Any]:
    """The scores without the prediction arrays (for JSON)."""
    return {k: v for k, v in result.items() if k not in ("y", "y_hat")}


def case_score_lines(label: str, cases: dict[str, Any]) -> list[str]:
    """One printed line per case (all, straight, curve) that has scores: n, CC, CE, RMSE, fit."""
    lines = []
    for case in ("all", "straight", "curve"):
        sc = cases[case]
        if sc["cc"] is not None:
            lines.append(f"{label:8s} {case:8s} n={sc['n']:5d}  CC {sc['cc']:.3f}  CE {sc['ce']:.3f}  "
                         f"RMSE {sc['rmse']:.4f} rad  fit {sc['fit']:.1f} %")
    return lines
