"""Section III.B of the paper on our logs: Table I (PCA), Fig 6 (straight/curve
RMSE between command and measured steering-wheel angle), Fig 7 (delay sweep).

Fig 6/7 compare `steering_wheel_angle_cmd` (what the delayed actuator received)
with `steering_wheel_angle` (measured). The PCA runs twice: on the raw
covariance, as the paper, where units decide the ranking, and on standardised
features. Because PCA says nothing about the target, features are also ranked
by what they tell about the future error e(t + tau).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from simcar.output.json_format import dumps, rounded, write_json
from simcar.errors import SimcarError
from simcar.logs import Log, find_logs, read_meta
from simcar.output.atomic import atomic_write_text
from simcar.learn.training_logs import common_period_s, load_logs
from simcar.metrics import rms
from simcar.learn.analysis_summary import PAPER, summary_markdown
from simcar.learn.nn.data import CURVE_THRESHOLD_RAD, FEATURE_PRESETS, NOMINAL, steering_error

PCA_FEATURES: tuple[str, ...] = (
    "steering_wheel_angle", "vx", "steering_wheel_torque", "turning_radius",
    "ax", "ay", "az", "vy", "vz", "wx", "wy", "wz",
    "wheel_speed_fr", "wheel_speed_fl", "wheel_speed_rr", "wheel_speed_rl",
)
"""The paper's Table I features: velocity, angular velocity and acceleration on three axes,
steering-wheel angle and torque, four wheel speeds, turning radius."""

RANK_FEATURES: tuple[str, ...] = PCA_FEATURES + (
    NOMINAL, "steering_wheel_angle_cmd", "yaw_rate_des", "lateral_error", "heading_error", "path_curvature_preview")
"""Candidates ranked by what they tell about e(t + tau) (those a log lacks are skipped)."""

COMMAND, MEASURED = "steering_wheel_angle_cmd", "steering_wheel_angle"
SHIFTS_S: tuple[float, ...] = tuple(round(0.02 * i, 2) for i in range(21))
"""Fig 7: the command is shifted right by 0, 0.02 ... 0.40 s."""
FIG6_WINDOW_S: tuple[float, float] = (20.0, 40.0)
RANK_TAPS = 10
"""History length (ticks) of the linear tap model used to rank features."""
MI_BINS = 16


ANALYSIS_COLUMNS = tuple(dict.fromkeys(PCA_FEATURES + (NOMINAL, COMMAND, "yaw_rate_des")))
"""Columns every analysed log must hold as finite numbers, except those a log imported from a car's
bag declares unrecorded (its metadata's `imported.missing_columns`): Figs 6-7 need only the command
and the measurement, Table I uses the PCA features all logs hold, the ranking needs the nominal
command; each part says what it skipped."""


def load_analysis_logs(paths: list[str | Path]) -> list[Log]:
    """The logs, each checked for the analysis columns it should hold (all, less what its bag lacks)."""
    logs = []
    for path in find_logs(list(paths)):
        unrecorded = set((read_meta(path).get("imported") or {}).get("missing_columns", ())) - {COMMAND, MEASURED}
        logs += load_logs([path], tuple(c for c in ANALYSIS_COLUMNS if c not in unrecorded), min_rows=RANK_TAPS + 2)
    common_period_s(logs)
    return logs


def common_columns(logs: list[Log], names: tuple[str, ...]) -> tuple[str, ...]:
    """The `names` every log holds as finite numbers, in the given order."""
    return tuple(f for f in names if all(f in lg.columns and np.all(np.isfinite(lg.columns[f])) for lg in logs))


def preset_support(logs: list[Log]) -> dict[str, list[str]]:
    """Feature preset -> the columns it needs that some log lacks (empty: the logs support it)."""
    have = common_columns(logs, tuple(dict.fromkeys(c for f in FEATURE_PRESETS.values() for c in f + (NOMINAL,))))
    return {name: [c for c in feats + (NOMINAL,) if c not in have] for name, feats in FEATURE_PRESETS.items()}


# ---------------------------------------------------------------- Table I: PCA
def pca_table(logs: list[Log], standardise: bool = False, features: tuple[str, ...] | None = None,
              n_select: int = 3) -> dict[str, Any]:
    """Eigenvalues and contribution rates Cr = lambda_i / sum(lambda) of the feature covariance.

    Each component is labelled by the not-yet-used feature with the largest |loading|
    (the paper names one feature per eigenvalue); the first `n_select` labels are the selection.
    `features` defaults to the PCA features all logs hold.
    """
    features = common_columns(logs, PCA_FEATURES) if features is None else features
    if len(features) < 2:
        raise SimcarError(f"the logs hold {len(features)} of the Table I features; PCA needs at least 2")
    data = np.concatenate([np.stack([log.columns[f] for f in features], axis=1) for log in logs])
    data = data[np.all(np.isfinite(data), axis=1)]
    if len(data) < len(features) + 1:
        raise SimcarError(f"only {len(data)} finite rows for PCA over {len(features)} features; use longer logs")
    centred = data - data.mean(axis=0)
    if standardise:
        std = centred.std(axis=0)
        centred = centred / np.where(std > 1e-12, std, 1.0)
    cov = centred.T @ centred / (len(centred) - 1)
    eigval, eigvec = np.linalg.eigh(cov)
    order = np.argsort(eigval)[::-1]
    eigval, eigvec = np.clip(eigval[order], 0.0, None), eigvec[:, order]
    cr = eigval / eigval.sum()
    used: set[int] = set()
    rows = []
    for i in range(len(features)):
        loading = np.abs(eigvec[:, i])
        j = max((j for j in range(len(features)) if j not in used), key=lambda j: loading[j])
        used.add(j)
        rows.append({"component": i + 1, "feature": features[j], "eigenvalue": float(eigval[i]),
                     "cr": float(cr[i]), "cumulative": float(cr[: i + 1].sum()),
                     "loading": float(eigvec[j, i])})
    return {"standardised": standardise, "rows": rows, "n_rows": int(len(data)),
            "selected": [r["feature"] for r in rows[:n_select]],
            "absent": [f for f in PCA_FEATURES if f not in features],
            "components_for_95": int(np.searchsorted(np.cumsum(cr), 0.95) + 1)}


# ---------------------------------------- ranking by information about e(t+tau)
def _binned_mutual_information(x: np.ndarray, y: np.ndarray, bins: int = MI_BINS) -> float:
    """Mutual information (nats) from a 2-D histogram over quantile bins."""
    def codes(v: np.ndarray) -> np.ndarray:
        edges = np.unique(np.quantile(v, np.linspace(0, 1, bins + 1)[1:-1]))
        return np.searchsorted(edges, v, side="right")
    cx, cy = codes(x), codes(y)
    joint = np.zeros((cx.max() + 1, cy.max() + 1))
    np.add.at(joint, (cx, cy), 1.0)
    joint /= joint.sum()
    px, py = joint.sum(axis=1, keepdims=True), joint.sum(axis=0, keepdims=True)
    nz = joint > 0
    return float(np.sum(joint[nz] * np.log(joint[nz] / (px @ py)[nz])))


def _tap_design(logs: list[Log], features: tuple[str, ...], horizon: int, taps: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows [f(k-taps+1) .. f(k) for each feature, 1] and targets e(k+horizon), over all logs."""
    xs, ys = [], []
    for log in logs:
        n = len(log)
        rows = np.arange(taps - 1, n - horizon)
        if len(rows) == 0:
            continue
        cols = [log.columns[f][rows - j] for f in features for j in range(taps)]
        xs.append(np.stack(cols + [np.ones(len(rows))], axis=1))
        ys.append(steering_error(log)[rows + horizon])
    if not xs:
        raise SimcarError(f"logs are shorter than {taps} taps + {horizon} ticks; use longer logs")
    return np.concatenate(xs), np.concatenate(ys)


def tap_r2(logs: list[Log], features: tuple[str, ...], horizon: int, taps: int = RANK_TAPS) -> float:
    """R^2 of a least-squares linear model of e(t+tau) on the features' tapped history."""
    x, y = _tap_design(logs, features, horizon, taps)
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    ss = np.sum((y - y.mean()) ** 2)
    return float(1.0 - np.sum((y - x @ coef) ** 2) / ss) if ss > 0 else float("nan")


def feature_ranking(logs: list[Log], horizon: int, taps: int = RANK_TAPS) -> dict[str, Any] | None:
    """Rank candidate features by |corr|, mutual information and tap-model R^2 with e(t+tau).

    None when a log lacks the nominal command (e(t+tau) cannot be formed). Presets the logs
    cannot support are left out of `preset_tap_r2`.
    """
    if NOMINAL not in common_columns(logs, (NOMINAL,)):
        return None
    candidates = list(common_columns(logs, RANK_FEATURES))
    x_now, y = _tap_design(logs, tuple(candidates), horizon, 1)
    rows = []
    for i, name in enumerate(candidates):
        v = x_now[:, i]
        corr = float(np.corrcoef(v, y)[0, 1]) if v.std() > 1e-12 and y.std() > 1e-12 else 0.0
        rows.append({"feature": name, "abs_corr": abs(corr), "mutual_information": _binned_mutual_information(v, y),
                     "tap_r2": tap_r2(logs, (name,), horizon, taps)})
    rows.sort(key=lambda r: -r["tap_r2"])
    support = preset_support(logs)
    presets = {name: tap_r2(logs, feats, horizon, taps) for name, feats in FEATURE_PRESETS.items()
               if not support[name]}
    return {"horizon_ticks": horizon, "taps": taps, "rows": rows, "preset_tap_r2": presets}


# -------------------------------------------------- Fig 6 and Fig 7: error, delay
def steering_rmse(logs: list[Log], threshold_rad: float = CURVE_THRESHOLD_RAD) -> dict[str, float]:
    """RMSE of command minus measurement on straight (|cmd| <= threshold), curve and all rows."""
    cmd = np.concatenate([log.columns[COMMAND] for log in logs])
    err = cmd - np.concatenate([log.columns[MEASURED] for log in logs])
    straight = np.abs(cmd) <= threshold_rad
    return {"rmse_straight": rms(err[straight]), "rmse_curve": rms(err[~straight]), "rmse_total": rms(err),
            "n_straight": int(straight.sum()), "n_curve": int((~straight).sum())}


def delay_sweep(logs: list[Log], shifts_s: tuple[float, ...] = SHIFTS_S) -> np.ndarray:
    """RMSE between measurement(t) and command(t - shift), the command linearly interpolated.

    Only rows with t - max(shift) inside the log count, so every shift is scored on the same rows.
    """
    max_shift = max(shifts_s)
    sq = np.zeros(len(shifts_s))
    count = 0
    for log in logs:
        t, cmd, meas = log.columns["t"], log.columns[COMMAND], log.columns[MEASURED]
        valid = t - max_shift >= t[0] - 1e-9
        for i, shift in enumerate(shifts_s):
            d = meas[valid] - np.interp(t[valid] - shift, t, cmd)
            sq[i] += float(np.sum(d * d))
        count += int(valid.sum())
    if count == 0:
        raise SimcarError(f"logs are shorter than the {max_shift} s delay sweep; use longer logs")
    return np.sqrt(sq / count)


def actuator_delay_s(logs: list[Log]) -> float | None:
    """The actuator's effective delay the logs record (dead time + lag), if all logs agree."""
    values = set()
    for log in logs:
        if "actuator_effective_delay_s" in log.meta:
            values.add(round(float(log.meta["actuator_effective_delay_s"]), 9))
            continue
        act = (log.meta.get("config") or {}).get("actuator") or {}
        if "dead_time_s" not in act:
            return None
        values.add(0.0 if act.get("ideal") else round(float(act["dead_time_s"]) + float(act.get("lag_tau_s", 0.0)), 9))
    return values.pop() if len(values) == 1 else None


def delay_analysis(logs: list[Log], shifts_s: tuple[float, ...] = SHIFTS_S) -> dict[str, Any]:
    """Fig 6 and Fig 7 numbers: straight/curve/total RMSE, the sweep, tau_hat and the delay share."""
    sweep = delay_sweep(logs, shifts_s)
    i = int(np.argmin(sweep))
    refined = shifts_s[i]
    if 0 < i < len(sweep) - 1:   # vertex of the parabola through the minimum and its neighbours
        a, b, c = sweep[i - 1], sweep[i], sweep[i + 1]
        denom = a - 2 * b + c
        if denom > 0:
            refined = shifts_s[i] + 0.5 * (a - c) / denom * (shifts_s[1] - shifts_s[0])
    out = {"tau_hat": float(shifts_s[i]), "tau_hat_refined": float(refined),
           "rmse_at_tau_hat": float(sweep[i]), "rmse_at_zero": float(sweep[0]),
           "delay_share": float(1.0 - sweep[i] / sweep[0]) if sweep[0] > 0 else float("nan"),
           "shifts_s": list(shifts_s), "sweep_rmse": sweep.tolist(),
           "actuator_delay_s": actuator_delay_s(logs), "sample_period_s": common_period_s(logs)}
    out.update(steering_rmse(logs))
    return out


def default_horizon_ticks(logs: list[Log]) -> int:
    """The delay the sweep finds, as a whole number (>= 1) of ticks: the trainer's default horizon."""
    tau = delay_analysis(logs)["tau_hat"]
    return max(1, int(round(tau / common_period_s(logs))))


def fig6_window(logs: list[Log], window_s: tuple[float, float] = FIG6_WINDOW_S) -> dict[str, Any]:
    """The 20 s window of the log with the most curve rows (the paper shows 20-40 s)."""
    log = max(logs, key=lambda lg: int(np.sum(np.abs(lg.columns[COMMAND]) > CURVE_THRESHOLD_RAD)))
    t = log.columns["t"] - log.columns["t"][0]
    length = window_s[1] - window_s[0]
    start = window_s[0] if t[-1] >= window_s[1] else max(0.0, t[-1] - length)
    sel = (t >= start) & (t <= start + length)
    return {"log": log.path.name if log.path else "", "t": t[sel].tolist(),
            "cmd": log.columns[COMMAND][sel].tolist(), "measured": log.columns[MEASURED][sel].tolist()}


# ----------------------------------------------------------------- outputs
def _plot_fig6(win: dict[str, Any], d: dict[str, Any], path: Path) -> None:
    from simcar.output.figures import new_figure, save_figure
    fig = new_figure(9, 4)
    ax = fig.add_subplot()
    ax.plot(win["t"], win["cmd"], label="command (steering_wheel_angle_cmd)")
    ax.plot(win["t"], win["measured"], label="measured (steering_wheel_angle)")
    for s in (-CURVE_THRESHOLD_RAD, CURVE_THRESHOLD_RAD):
        ax.axhline(s, color="grey", lw=0.6, ls=":")
    ax.set(xlabel="time in run (s)", ylabel="steering-wheel angle (rad)",
           title=f"Fig 6: {win['log']}; RMSE straight {d['rmse_straight']:.4f}, curve {d['rmse_curve']:.4f}, "
                 f"total {d['rmse_total']:.4f} rad")
    ax.legend(loc="best")
    save_figure(fig, path)


def _plot_fig7(d: dict[str, Any], path: Path) -> None:
    from simcar.output.figures import new_figure, save_figure
    fig = new_figure(7, 4)
    ax = fig.add_subplot()
    ax.plot(d["shifts_s"], d["sweep_rmse"], "o-")
    ax.axvline(d["tau_hat"], color="C3", ls="--", label=f"tau_hat = {d['tau_hat']:.2f} s")
    ax.set(xlabel="command shifted right by dt (s)", ylabel="RMSE (rad)",
           title=f"Fig 7: delay share {100 * d['delay_share']:.1f} % (paper 71.3 %)")
    ax.legend()
    save_figure(fig, path)


def analyze(logs: list[Log], out_dir: str | Path | None = None) -> dict[str, Any]:
    """Everything `simcar analyze` computes; with `out_dir`, also the PNGs, summary.md and analysis.json."""
    delay = delay_analysis(logs)
    horizon = max(1, int(round(delay["tau_hat"] / delay["sample_period_s"])))
    result = {"n_logs": len(logs), "n_rows": int(sum(len(lg) for lg in logs)),
              "logs": [lg.path.name if lg.path else "" for lg in logs],
              "pca_raw": pca_table(logs), "pca_standardised": pca_table(logs, standardise=True),
              "ranking": feature_ranking(logs, horizon), "preset_support": preset_support(logs),
              "delay": delay, "fig6": fig6_window(logs),
              "paper": PAPER}
    if out_dir is not None:
        out = Path(out_dir)
        _plot_fig6(result["fig6"], delay, out / "fig6_steering.png")
        _plot_fig7(delay, out / "fig7_delay.png")
        atomic_write_text(out / "summary.md", summary_markdown(result))
        write_json(out / "analysis.json", result)
    return result


def headline(result: dict[str, Any]) -> dict[str, Any]:
    """The one JSON object `--json` prints."""
    d = result["delay"]
    keys = ("tau_hat", "tau_hat_refined", "delay_share", "rmse_straight", "rmse_curve", "rmse_total",
            "rmse_at_zero", "rmse_at_tau_hat", "actuator_delay_s")
    return rounded({**{k: d[k] for k in keys}, "n_logs": result["n_logs"], "n_rows": result["n_rows"],
                      "pca_selected_raw": result["pca_raw"]["selected"],
                      "pca_selected_standardised": result["pca_standardised"]["selected"],
                      "table1": [{k: r[k] for k in ("feature", "eigenvalue", "cr")} for r in result["pca_raw"]["rows"]],
                      "preset_tap_r2": result["ranking"]["preset_tap_r2"] if result["ranking"] else None,
                      "preset_support": result["preset_support"]}, digits=None)


def main(args) -> int:
    logs = load_analysis_logs(args.logs)
    result = analyze(logs, args.out)
    if args.json:
        print(dumps(headline(result), digits=None))
    else:
        d = result["delay"]
        print(f"Table I (raw PCA) selects: {', '.join(result['pca_raw']['selected'])}")
        print(f"RMSE straight {d['rmse_straight']:.4f}  curve {d['rmse_curve']:.4f}  total {d['rmse_total']:.4f} rad")
        print(f"tau_hat {d['tau_hat']:.2f} s, delay share {100 * d['delay_share']:.1f} %  (paper 0.20 s, 71.3 %)")
        if result["pca_raw"]["absent"]:
            print(f"Table I without {', '.join(result['pca_raw']['absent'])} (not in every log)")
        for name, lacks in result["preset_support"].items():
            print(f"features '{name}': " + ("supported" if not lacks else
                  f"not supported, the logs lack {', '.join(lacks)}"))
        if result["ranking"] is None:
            print(f"feature ranking skipped: a log lacks {NOMINAL}")
        print(f"wrote {Path(args.out) / 'summary.md'}, analysis.json, fig6_steering.png, fig7_delay.png")
    return 0
