"""How a model learned and how far it generalises: learning curves, prediction
against truth on a held-out run, CC/CE against training-set size, and the
ceiling that the actuator's random part sets on CC and CE.

`simcar evaluate --learning MODEL LOGS` writes learning_curve.png,
heldout_prediction.png, size_curve.png and learning.json. The size curve
trains small ensembles on the first n samples of every training run (`prefix_per_log`)
and scores each on the held-out test runs.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from simcar.errors import SimcarError
from simcar.output.figures import new_figure, save_figure
from simcar.logs import Log
from simcar.learn.nn.artifact import ModelArtifact
from simcar.learn.nn.data import MEASURED, run_splits, split_windows, whole_windows
from simcar.learn.nn.scoring import scores, window_scores

SIZE_CURVE_SAMPLES: tuple[int, ...] = (250, 500, 1000, 2000, 4000, 8000, 16000)
SIZE_CURVE_ENSEMBLE = 3
SIZE_CURVE_EPOCHS = 40


def random_disturbance_std_rad(actuator: dict[str, Any]) -> float:
    """The std (rad) of the OU disturbance of the actuator model the `[actuator]` table names: the EPS's
    on its reference (`eps_disturbance_std_rad`), the dead-time model's on its output
    (`disturbance_std_rad`)."""
    return actuator["eps_disturbance_std_rad" if actuator.get("model", "dead_time") == "eps" else "disturbance_std_rad"]


def random_ceiling(cfg: dict[str, Any], horizon_ticks: int, period_s: float, target_var: float,
                   sees_measured_angle: bool) -> dict[str, float]:
    """Best CC and CE any predictor of e(t + h) can reach when the actuator's random part is unpredictable.

    `cfg` is the config the logs were made with (`SimConfig.to_dict()`, from their metadata). The random
    part is an Ornstein-Uhlenbeck disturbance (std s, correlation time T_c) plus white
    measurement noise (std n). A model whose features include the measured angle can carry the
    disturbance over the horizon: left over s^2 (1 - exp(-2 h / T_c)) + n^2; one that does not see
    it (the `default` features) is left with s^2 + n^2. CE <= 1 - left over / var(e), CC <= sqrt of that."""
    act = cfg["actuator"]
    s, n, tc = random_disturbance_std_rad(act), act["measurement_noise_std_rad"], act["disturbance_corr_time_s"]
    if act.get("ideal"):
        s = n = 0.0
    carried = math.exp(-2.0 * horizon_ticks * period_s / tc) if sees_measured_angle else 0.0
    left = s * s * (1.0 - carried) + n * n
    ce = max(0.0, 1.0 - left / target_var) if target_var > 0 else float("nan")
    return {"ce": ce, "cc": math.sqrt(ce), "random_std_rad": math.sqrt(left)}


def plot_learning_curve(art: ModelArtifact, path: Path) -> None:
    """Members' mean training and validation loss (1/2 MSE, standardised) per epoch."""
    t = art.training
    if "train_loss_per_epoch" not in t:
        raise SimcarError("this model records no per-epoch losses; retrain it with this simcar")
    fig = new_figure(6.5, 3.6)
    ax = fig.subplots()
    epochs = np.arange(1, len(t["train_loss_per_epoch"]) + 1)
    ax.plot(epochs, t["train_loss_per_epoch"], label="training")
    ax.plot(epochs, t["val_loss_per_epoch"], label="validation (whole held-back runs)")
    ax.set(xlabel="epoch", ylabel="loss (1/2 MSE, standardised)", yscale="log",
           title=f"learning curve: {art.spec.arch.upper()} x{art.ensemble_size}, {t['n_train']} training samples")
    ax.legend()
    save_figure(fig, path)


def heldout_prediction(art: ModelArtifact, logs: list[Log]) -> tuple[Log, dict[str, Any]]:
    """The longest held-out test run and the model's scores on it (with predictions)."""
    splits, _ = run_splits(logs)
    test = [lg for lg, sp in zip(logs, splits) if sp == "test"]
    if not test:
        raise SimcarError("the logs hold no held-out test run; give a `simcar collect` folder")
    log = max(test, key=len)
    w = whole_windows([log], art.features, art.spec.taps, art.spec.error_taps, art.horizon_ticks)
    return log, window_scores(art, w)


def plot_heldout(log: Log, scored: dict[str, Any], period_s: float, path: Path) -> None:
    fig = new_figure(10, 3.4)
    ax = fig.subplots()
    t = np.arange(len(scored["y"])) * period_s
    ax.plot(t, scored["y"], lw=1.0, label="measured e(t+tau)")
    ax.plot(t, scored["y_hat"], lw=1.0, label="predicted")
    a = scored["all"]
    ax.set(xlabel="time (s)", ylabel="rad", title=f"held-out run {log.path.name if log.path else ''} "
           f"(speed scale {log.meta.get('speed_scale')}, seed {log.meta.get('seed')}): CC {a['cc']:.3f}, CE {a['ce']:.3f}")
    ax.legend(loc="upper right", fontsize="small")
    save_figure(fig, path)


def size_curve(logs: list[Log], horizon: int, sizes: tuple[int, ...] = SIZE_CURVE_SAMPLES,
               ensemble: int = SIZE_CURVE_ENSEMBLE, epochs: int = SIZE_CURVE_EPOCHS, seed: int = 0,
               case: str = "all", workers: int = 1) -> list[dict[str, Any]]:
    """CC / CE on the held-out runs of ensembles trained on growing prefixes of the training runs, on
    `workers` processes (the same rows on any number)."""
    from simcar.learn.nn.train import train_models
    splits, _ = run_splits(logs)
    n_train = len(split_windows(logs, ("vx",), 1, 0, horizon, case, splits)["train"])
    chosen = [s for s in sizes if s < n_train] + [n_train]
    jobs = [dict(arch="tdnn", horizon=horizon, ensemble=ensemble, seed=seed, max_epochs=epochs, case=case,
                 max_train_samples=size) for size in chosen]
    rows = []
    for art, _ in train_models(logs, jobs, workers):
        test = art.metrics["test"]
        rows.append({"samples": art.training["n_train"], "cc": test[case]["cc"], "ce": test[case]["ce"],
                     "curve_cc": test["curve"]["cc"], "curve_ce": test["curve"]["ce"]})
    return rows


def plot_size_curve(rows: list[dict[str, Any]], path: Path) -> None:
    fig = new_figure(6.5, 3.6)
    ax = fig.subplots()
    n = [r["samples"] for r in rows]
    for key, label in (("cc", "CC all"), ("ce", "CE all"), ("curve_cc", "CC curve"), ("curve_ce", "CE curve")):
        ax.plot(n, [r[key] for r in rows], "o-", label=label)
    ax.set(xscale="log", xlabel="training samples", ylabel="score on held-out runs",
           title="CC / CE against training-set size")
    ax.legend()
    save_figure(fig, path)


def learning_report(art: ModelArtifact, logs: list[Log], out_dir: str | Path, size_sizes=SIZE_CURVE_SAMPLES,
                    ensemble: int = SIZE_CURVE_ENSEMBLE, epochs: int = SIZE_CURVE_EPOCHS,
                    workers: int = 1) -> dict[str, Any]:
    """All three figures and the ceiling (the size curve's ensembles on `workers` processes); returns
    what learning.json holds."""
    out = Path(out_dir)
    plot_learning_curve(art, out / "learning_curve.png")
    log, scored = heldout_prediction(art, logs)
    plot_heldout(log, scored, art.sample_period_s, out / "heldout_prediction.png")
    rows = size_curve(logs, art.horizon_ticks, size_sizes, ensemble, epochs, workers=workers)
    plot_size_curve(rows, out / "size_curve.png")
    splits, _ = run_splits(logs)
    test = split_windows(logs, art.features, art.spec.taps, art.spec.error_taps, art.horizon_ticks, "all", splits)["test"]
    sees = MEASURED in art.features
    ceiling = {}
    for case, mask in (("all", np.ones(len(test), bool)), ("curve", test.curve)):
        if mask.sum() > 1 and "config" in logs[0].meta:
            ceiling[case] = random_ceiling(logs[0].meta["config"], art.horizon_ticks, art.sample_period_s,
                                           float(np.var(test.y[mask])), sees)
    return {"heldout_run": log.path.name if log.path else "", "heldout_scores": scores(scored["y"], scored["y_hat"]),
            "size_curve": rows, "ceiling": ceiling}
