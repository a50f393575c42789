"""Tapped-delay datasets for predicting the future steering error.

The error is `e = steering_wheel_angle_cmd_nominal - steering_wheel_angle`
(rad at the steering wheel). A sample at row k of a log holds the feature rows
k-m+1 .. k (m taps, oldest first), for NARX the errors at rows k-q+1 .. k, and
the target e[k+h] (h = horizon in ticks). Everything at rows <= k is known
online at tick k.

With compensation in the loop (closed-loop retraining) the measured angle
already holds the effect of the compensation u sent h ticks earlier (h = the
dead time, the horizon), so the error the compensator has to cancel is
`e = nominal - measured + u(t - h)` (`target_error`); for an uncompensated log
u = 0 and it is the plain error.

Splits are by whole run (`run_splits`): a log whose metadata names its `split`
(train / val / test, as `simcar collect` writes) goes whole into that split;
other sets of 3 or more logs are dealt out whole, in order (every 7th log from
the 6th to validation, from the 7th to test; with fewer, the last two logs). Only one
or two logs are each cut by time into contiguous 70 / 15 / 15 % blocks
(`by: block`). A sample belongs to a split only when every row it touches
(k-m+1 .. k+h) lies inside it. Standardisation is fitted on training samples alone.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simcar.errors import SimcarError
from simcar.logs import AFTER_ACT_COLUMNS, EXTRA_COLUMNS, REQUIRED_COLUMNS, TRUE_COLUMNS, Log

NOMINAL = "steering_wheel_angle_cmd_nominal"
MEASURED = "steering_wheel_angle"
COMPENSATION = "compensation"
ERROR_COLUMNS: tuple[str, ...] = (NOMINAL, MEASURED)
"""The columns the error e is formed from (and `compensation` where a log has it)."""

FEATURE_PRESETS: dict[str, tuple[str, ...]] = {
    "paper": ("steering_wheel_angle", "steering_wheel_torque", "vx"),
    "default": ("steering_wheel_angle_cmd_nominal", "vx", "yaw_rate_des", "path_curvature_preview"),
}
"""`paper`: the PCA selection of section II.A. `default`: the nominal command's history,
which the compensation does not feed back into (docs/design.md, Pitfalls), and the
planner's preview of the path curvature ahead (what the paper's preview waypoints give the
upper layer): together they tell where the nominal command is going over the delay."""

FEATURE_COLUMNS: tuple[str, ...] = tuple(c for c in REQUIRED_COLUMNS + EXTRA_COLUMNS
                                         if c != "t" and c not in TRUE_COLUMNS + AFTER_ACT_COLUMNS)
"""Every log column that may be a feature: what the car measured before the tick's command, never the
plant's truth (simcar.logs.TRUE_COLUMNS) nor what the compensator itself wrote (AFTER_ACT_COLUMNS)."""

SPLIT_FRACTIONS: tuple[float, float, float] = (0.70, 0.15, 0.15)
"""Block split of one or two logs."""
BLOCKS: tuple[str, ...] = ("train", "val", "test")
RUN_SPLIT_PERIOD = 7
"""Logs without a `split` in their metadata: log i is validation when i % 7 == 5, test when i % 7 == 6."""

CURVE_THRESHOLD_RAD = 0.2
"""|steering-wheel angle| above this is a curve (paper, Fig 6)."""
CASES: tuple[str, ...] = ("all", "straight", "curve")
"""Which targets a dataset keeps; `curve`: |nominal command| at the target row > CURVE_THRESHOLD_RAD."""


def resolve_features(names: list[str] | tuple[str, ...] | None) -> tuple[str, ...]:
    """Feature columns from names and/or preset names; `None` gives the `default` preset."""
    if not names:
        return FEATURE_PRESETS["default"]
    out: list[str] = []
    for name in names:
        if name in FEATURE_PRESETS:
            out.extend(FEATURE_PRESETS[name])
        elif name in FEATURE_COLUMNS:
            out.append(name)
        else:
            raise SimcarError(f"unknown feature {name!r}; use log columns such as vx or "
                              f"steering_wheel_torque, or a preset ({', '.join(FEATURE_PRESETS)})")
    return tuple(dict.fromkeys(out))


def steering_error(log: Log) -> np.ndarray:
    """e = nominal command - measured steering-wheel angle, per row (rad)."""
    return log.columns[NOMINAL] - log.columns[MEASURED]


def actuator_delay_ticks(log: Log, default: int) -> int:
    """The run's actuator dead time in ticks, from its metadata (`default` when the log does not say)."""
    delay_s = log.meta.get("actuator_effective_delay_s")
    if delay_s is None or not np.isfinite(delay_s):
        return default
    return int(round(float(delay_s) / log.sample_period_s))


def target_error(log: Log, default_delay_ticks: int) -> np.ndarray:
    """The error the compensator has to cancel, per row (rad): `nominal - measured + u(t - D)`.

    The measured angle at t answers the command sent D ticks earlier (D = the run's actuator dead
    time, `default_delay_ticks` when the log does not record it), nominal + u; adding that u back
    gives the error of the nominal command alone. Rows before the first D use u = 0."""
    e = steering_error(log)
    u = log.columns.get(COMPENSATION)
    delay_ticks = actuator_delay_ticks(log, default_delay_ticks)
    if u is None or delay_ticks < 1 or not np.any(u):
        return e
    shifted = np.zeros_like(e)
    shifted[delay_ticks:] = u[:-delay_ticks]
    return e + shifted


def horizon_ticks(horizon_s: float, period_s: float) -> int:
    """The horizon as a whole, positive number of ticks; anything else is an error."""
    ticks = horizon_s / period_s
    if not np.isfinite(ticks) or abs(ticks - round(ticks)) > 1e-6 or round(ticks) < 1:
        raise SimcarError(f"--horizon {horizon_s} s is not a whole positive number of {period_s} s ticks; "
                          f"use a multiple such as {4 * period_s:g}")
    return int(round(ticks))


def block_bounds(n_rows: int, case_rows: np.ndarray | None = None) -> dict[str, tuple[int, int]]:
    """Row ranges [start, stop) of the train, validation and test blocks of a run.

    The cuts fall at 70 % and 85 % of the rows, or, when `case_rows` (bool per row) marks the rows
    of one case, at 70 % and 85 % of that case's rows, so each block holds its share of the case.
    """
    idx = np.flatnonzero(case_rows) if case_rows is not None else np.zeros(0, dtype=np.int64)
    if len(idx) >= 3:
        a = int(idx[int(round(SPLIT_FRACTIONS[0] * (len(idx) - 1)))])
        b = int(idx[int(round((SPLIT_FRACTIONS[0] + SPLIT_FRACTIONS[1]) * (len(idx) - 1)))])
    else:
        a = int(round(SPLIT_FRACTIONS[0] * n_rows))
        b = int(round((SPLIT_FRACTIONS[0] + SPLIT_FRACTIONS[1]) * n_rows))
    return {"train": (0, a), "val": (a, b), "test": (b, n_rows)}


def case_rows(log: Log, case: str) -> np.ndarray | None:
    """Rows whose target belongs to `case` (`curve`: |nominal command| > 0.2 rad); None for `all`."""
    if case not in CASES:
        raise SimcarError(f"unknown case {case!r}; choose one of {', '.join(CASES)}")
    if case == "all":
        return None
    curve = np.abs(log.columns[NOMINAL]) > CURVE_THRESHOLD_RAD
    return curve if case == "curve" else ~curve


def log_block_bounds(log: Log, case: str = "all") -> dict[str, tuple[int, int]]:
    """The blocks of one log for one case."""
    return block_bounds(len(log), case_rows(log, case))


def sample_rows(start: int, stop: int, span: int, horizon: int) -> np.ndarray:
    """Current rows k of the samples that fit inside [start, stop) with `span` past rows and the target."""
    first, last = start + span - 1, stop - 1 - horizon
    return np.arange(first, last + 1) if last >= first else np.zeros(0, dtype=np.int64)


def min_rows(taps: int, horizon: int) -> int:
    """Shortest log that leaves at least 2 samples in every block."""
    return int(np.ceil((taps + horizon + 1) / SPLIT_FRACTIONS[2]))


@dataclass
class Windows:
    """Samples of one block: raw feature windows, past errors, targets and where they came from."""

    x: np.ndarray          # (S, taps, F) features, rows k-taps+1 .. k
    e_past: np.ndarray     # (S, error_taps) errors, rows k-q+1 .. k (width 0 unless NARX)
    y: np.ndarray          # (S,) target e[k + horizon], rad
    curve: np.ndarray      # (S,) bool, |nominal command| at the target row > CURVE_THRESHOLD_RAD
    log_index: np.ndarray  # (S,) which log
    row: np.ndarray        # (S,) current row k

    def __len__(self) -> int:
        return len(self.y)

    def subset(self, index: np.ndarray) -> "Windows":
        return Windows(self.x[index], self.e_past[index], self.y[index], self.curve[index],
                       self.log_index[index], self.row[index])

    @staticmethod
    def concat(parts: list["Windows"]) -> "Windows":
        return Windows(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                         ("x", "e_past", "y", "curve", "log_index", "row")))


def log_windows(log: Log, features: tuple[str, ...], taps: int, error_taps: int, horizon: int,
                start: int, stop: int, log_index: int = 0) -> Windows:
    """All samples of `log` whose rows lie in [start, stop)."""
    span = max(taps, error_taps, 1)
    rows = sample_rows(start, stop, span, horizon)
    data = np.stack([log.columns[f] for f in features], axis=1)
    err = target_error(log, horizon)
    x = np.stack([data[rows - taps + 1 + j] for j in range(taps)], axis=1) if len(rows) else \
        np.zeros((0, taps, len(features)))
    e_past = np.stack([err[rows - error_taps + 1 + j] for j in range(error_taps)], axis=1) \
        if error_taps and len(rows) else np.zeros((len(rows), error_taps))
    curve = np.abs(log.columns[NOMINAL][rows + horizon]) > CURVE_THRESHOLD_RAD
    return Windows(x, e_past, err[rows + horizon], curve, np.full(len(rows), log_index), rows)


def run_splits(logs: list[Log]) -> tuple[list[str], str]:
    """(split per log, how): `run` (each log whole in train / val / test) or `block` (1-2 logs, cut by time)."""
    named = [lg.meta.get("split") for lg in logs]
    if all(n in BLOCKS for n in named) and set(named) == set(BLOCKS):
        return [str(n) for n in named], "run"
    if len(logs) < 3:
        return ["block"] * len(logs), "block"
    out = ["val" if i % RUN_SPLIT_PERIOD == RUN_SPLIT_PERIOD - 2 else
           "test" if i % RUN_SPLIT_PERIOD == RUN_SPLIT_PERIOD - 1 else "train" for i in range(len(logs))]
    if "test" not in out:
        out[-1] = "test"
    if "val" not in out:
        out[-2] = "val"
    return out, "run"


def split_summary(logs: list[Log], splits: list[str]) -> dict:
    """What model.json records of a split: the logs of each part and whether the test runs' seeds
    and speed scales are disjoint from those of the training and validation runs."""
    def keys(parts: tuple[str, ...], key: str) -> set:
        return {lg.meta.get(key) for lg, sp in zip(logs, splits) if sp in parts}
    out: dict = {b: [lg.path.name if lg.path else f"log{i}" for i, (lg, sp) in enumerate(zip(logs, splits))
                     if sp == b] for b in BLOCKS}
    if "block" not in splits:
        for key in ("seed", "speed_scale"):
            out[f"test_{key}s_disjoint"] = not (keys(("test",), key) & keys(("train", "val"), key))
    return out


def split_windows(logs: list[Log], features: tuple[str, ...], taps: int, error_taps: int,
                  horizon: int, case: str = "all", splits: list[str] | None = None) -> dict[str, Windows]:
    """Train / val / test samples of one case over all logs, split as `run_splits` says."""
    splits = splits if splits is not None else run_splits(logs)[0]
    need = min_rows(max(taps, error_taps), horizon) if "block" in splits else max(taps, error_taps, 1) + horizon + 2
    parts: dict[str, list[Windows]] = {b: [] for b in BLOCKS}
    for i, (log, split) in enumerate(zip(logs, splits)):
        if len(log) < need:
            raise SimcarError(f"log {log.path} has {len(log)} rows; taps + horizon need at least {need} "
                              "to fill train/val/test blocks; use longer runs or fewer --taps")
        bounds = log_block_bounds(log, case) if split == "block" else {split: (0, len(log))}
        for block, (start, stop) in bounds.items():
            parts[block].append(log_windows(log, features, taps, error_taps, horizon, start, stop, i))
    return {b: select_case(Windows.concat(p), case) if p else _empty(features, taps, error_taps)
            for b, p in parts.items()}


def _empty(features: tuple[str, ...], taps: int, error_taps: int) -> Windows:
    z = np.zeros(0)
    return Windows(np.zeros((0, taps, len(features))), np.zeros((0, error_taps)), z, z.astype(bool),
                   z.astype(np.int64), z.astype(np.int64))


def case_mask(curve: np.ndarray, case: str) -> np.ndarray:
    """Samples of a case, from their curve flags."""
    return np.ones(len(curve), bool) if case == "all" else (curve if case == "curve" else ~curve)


def select_case(windows: Windows, case: str) -> Windows:
    """Samples of one case (`all`, `straight`, `curve`)."""
    return windows if case == "all" else windows.subset(np.flatnonzero(case_mask(windows.curve, case)))


def whole_windows(logs: list[Log], features: tuple[str, ...], taps: int, error_taps: int,
                  horizon: int) -> Windows:
    """Every sample of every log (for logs a model never saw)."""
    return Windows.concat([log_windows(log, features, taps, error_taps, horizon, 0, len(log), i)
                           for i, log in enumerate(logs)])


def prefix_per_log(windows: Windows, n_samples: int) -> Windows:
    """About `n_samples` samples: a contiguous prefix of each log's samples, sized by its share."""
    if n_samples >= len(windows):
        return windows
    keep = np.zeros(len(windows), dtype=bool)
    logs, counts = np.unique(windows.log_index, return_counts=True)
    quotas = np.floor(counts * n_samples / len(windows)).astype(int)
    quotas[np.argsort(-(counts * n_samples / len(windows) - quotas))[: n_samples - quotas.sum()]] += 1
    for log, quota in zip(logs, quotas):
        keep[np.flatnonzero(windows.log_index == log)[:quota]] = True
    return windows.subset(np.flatnonzero(keep))


@dataclass(frozen=True)
class Normalisation:
    """Per-feature and target mean/std, and each feature's training range, fitted on training samples only."""

    feature_mean: np.ndarray
    feature_std: np.ndarray
    target_mean: float
    target_std: float
    feature_min: np.ndarray | None = None   # None: a model saved before ranges were recorded
    feature_max: np.ndarray | None = None

    @staticmethod
    def fit(train: Windows) -> "Normalisation":
        if len(train) < 2:
            raise SimcarError(f"only {len(train)} training sample(s); use longer logs or fewer --taps")
        current = train.x[:, -1, :]
        std = current.std(axis=0)
        t_std = float(train.y.std())
        return Normalisation(current.mean(axis=0), np.where(std > 1e-12, std, 1.0),
                             float(train.y.mean()), t_std if t_std > 1e-12 else 1.0,
                             current.min(axis=0), current.max(axis=0))

    def inputs(self, w: Windows) -> tuple[np.ndarray, np.ndarray]:
        """Standardised (x (S, taps, F), e_past (S, q)); past errors use the target's scale."""
        return (w.x - self.feature_mean) / self.feature_std, (w.e_past - self.target_mean) / self.target_std

    def target(self, y: np.ndarray) -> np.ndarray:
        return (y - self.target_mean) / self.target_std

    def to_dict(self) -> dict:
        out = {"feature_mean": self.feature_mean.tolist(), "feature_std": self.feature_std.tolist(),
               "target_mean": self.target_mean, "target_std": self.target_std}
        if self.feature_min is not None and self.feature_max is not None:
            out.update(feature_min=self.feature_min.tolist(), feature_max=self.feature_max.tolist())
        return out

    @staticmethod
    def from_dict(d: dict) -> "Normalisation":
        lo, hi = d.get("feature_min"), d.get("feature_max")
        return Normalisation(np.asarray(d["feature_mean"], float), np.asarray(d["feature_std"], float),
                             float(d["target_mean"]), float(d["target_std"]),
                             None if lo is None else np.asarray(lo, float), None if hi is None else np.asarray(hi, float))
