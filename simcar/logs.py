"""The run log: one Parquet file per run, one row per control tick.

Column names follow the Dataspeed drive-by-wire messages. The run's config,
seed, simcar version, track and end status live in the file's metadata under
the key ``simcar`` (JSON). Files are written to a temporary name and renamed,
so a crash never leaves half a log behind.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from simcar.output.atomic import atomic_write
from simcar.output.json_format import dumps
from simcar.errors import SimcarError

REQUIRED_COLUMNS: tuple[str, ...] = (
    "t", "x", "y", "z", "yaw", "qx", "qy", "qz", "qw",
    "vx", "vy", "vz", "wx", "wy", "wz", "ax", "ay", "az",
    "steering_wheel_angle_cmd_nominal", "steering_wheel_angle_cmd", "steering_wheel_angle",
    "steering_wheel_torque",
    "wheel_speed_fl", "wheel_speed_fr", "wheel_speed_rl", "wheel_speed_rr",
    "turning_radius", "v_des", "yaw_rate_des", "throttle", "brake",
    "s", "lateral_error", "heading_error", "compensation", "predicted_error",
)
"""Every log has these (SI units, radians; rates and accelerations in the vehicle frame)."""

EXTRA_COLUMNS: tuple[str, ...] = (
    "steering_wheel_angle_true",   # actuator output before measurement noise
    "steer_angle_fl", "steer_angle_fr",   # road-wheel angles of the front knuckles
    "wheel_angle_fl", "wheel_angle_fr", "wheel_angle_rl", "wheel_angle_rr",   # spin angles, for replay
    "roll", "pitch", "speed",
    "path_curvature_preview",   # 1/m: reference-path curvature PREVIEW_TIME_S ahead of the car (planner's preview)
    "predicted_error_spread",   # rad: the ensemble members' std of predicted_error (NaN without a learned model)
    "compensation_authority",   # [0, 1]: the learned compensator's authority factor (NaN without one)
    # the plant's truth, for metrics, figures and the video only (x, y, yaw, vx, vy, wz, s, lateral_error and
    # heading_error above are what the car measured and estimated; equal to these with ideal sensors)
    "true_x", "true_y", "true_yaw", "true_vx", "true_vy", "true_wz", "true_s", "true_lateral_error",
    "true_heading_error",
)
"""Also written by simcar's own runs: what replay and analysis need beyond the required set."""

TRUE_PREFIX = "true_"
TRUE_COLUMNS: tuple[str, ...] = tuple(c for c in EXTRA_COLUMNS if c.startswith(TRUE_PREFIX)) + (
    "steering_wheel_angle_true",)
"""The plant's truth in the log: for metrics, figures and the video; no controller, compensator or
learner reads them (the INS's other outputs, z, vz, wx, wy, roll, pitch and the quaternion, are
logged as the plant has them: their sensor errors are not modelled yet)."""
AFTER_ACT_COLUMNS: tuple[str, ...] = ("steering_wheel_angle_cmd", "compensation", "predicted_error",
                                      "predicted_error_spread", "compensation_authority")
"""Columns written when the tick's command is sent, after the compensator ran: not features of a model
that runs before them."""


def true_column(columns: dict[str, np.ndarray], name: str) -> np.ndarray:
    """The plant's true `name` (x, y, yaw, lateral_error, ...) where the log has it, else `name` itself
    (a log from a real car, or one written before the sensors were modelled)."""
    return columns.get(TRUE_PREFIX + name, columns[name])


PREVIEW_TIME_S = 0.5
"""How far ahead (at the current speed) `path_curvature_preview` reads the path."""
METADATA_KEY = b"simcar"
LOG_FORMAT_VERSION = 1


@dataclass
class Log:
    """A loaded log: columns as float64 arrays, and the run's metadata."""

    columns: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["t"]) if "t" in self.columns else 0

    @property
    def sample_period_s(self) -> float:
        return float(self.meta.get("control_period_s", np.median(np.diff(self.columns["t"]))))





def _atomic_write_table(table: pa.Table, path: Path) -> None:
    path = Path(path)
    if path.exists() and path.is_dir():
        raise SimcarError(f"output {path} is a directory; give a file name ending in .parquet")
    atomic_write(path, lambda tmp: pq.write_table(table, tmp, compression="zstd"))


def write_log(path: str | Path, columns: dict[str, np.ndarray], meta: dict[str, Any],
              required: tuple[str, ...] = REQUIRED_COLUMNS) -> Path:
    """Write a log atomically; every `required` column must be present (an imported log has fewer)."""
    missing = [c for c in required if c not in columns]
    if missing:
        raise SimcarError(f"log is missing columns {missing}")
    arrays = {name: pa.array(np.asarray(values, dtype=np.float64)) for name, values in columns.items()}
    table = pa.table(arrays)
    meta = dict(meta, log_format_version=LOG_FORMAT_VERSION)
    table = table.replace_schema_metadata({METADATA_KEY: dumps(meta, digits=None).encode()})
    _atomic_write_table(table, Path(path))
    return Path(path)


def read_meta(path: str | Path) -> dict[str, Any]:
    """Only the metadata of a log (cheap: reads the footer)."""
    path = Path(path)
    try:
        schema = pq.read_schema(path)
    except FileNotFoundError:
        raise SimcarError(f"log {path} does not exist; pass a .parquet file written by simcar") from None
    except (pa.ArrowInvalid, OSError) as exc:
        raise SimcarError(f"log {path} is not a readable Parquet file ({_short(exc)}); re-run collect/drive") from None
    raw = (schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        return {}
    try:
        return json.loads(raw)
    except json.JSONDecodeError:
        raise SimcarError(f"log {path} has corrupt simcar metadata; re-run collect/drive to rewrite it") from None


def _short(exc: Exception) -> str:
    return str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__


def read_log(path: str | Path, required: tuple[str, ...] = REQUIRED_COLUMNS) -> Log:
    """Load and validate a log: it must hold `required` as finite-or-NaN float columns."""
    path = Path(path)
    if path.is_dir():
        raise SimcarError(f"{path} is a folder; pass log files, or use a command that takes folders")
    meta = read_meta(path)
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as exc:
        raise SimcarError(f"log {path} is not a readable Parquet file ({_short(exc)}); re-run collect/drive") from None
    missing = [c for c in required if c not in table.column_names]
    if missing:
        if "imported" in meta:
            raise SimcarError(f"log {path} (imported from {meta['imported'].get('kind', 'a bag')}) lacks column(s) "
                              f"{', '.join(missing)}, which its bag does not record; use a stage or features "
                              "that need only recorded signals (train --features paper)")
        raise SimcarError(f"log {path} lacks column(s) {', '.join(missing)}; it was not written by this simcar")
    columns: dict[str, np.ndarray] = {}
    for name in table.column_names:
        col = table.column(name)
        if not (pa.types.is_floating(col.type) or pa.types.is_integer(col.type)):
            if name in required:
                raise SimcarError(f"log {path} column {name!r} has type {col.type}, expected numbers")
            continue
        columns[name] = col.to_numpy(zero_copy_only=False).astype(np.float64)
    if len(columns.get("t", ())) < 2:
        raise SimcarError(f"log {path} has fewer than 2 rows; it holds no usable run")
    t = columns["t"]
    dt = np.diff(t)
    if not np.all(np.isfinite(t)) or np.any(dt <= 0):
        raise SimcarError(f"log {path} has a time column that is not strictly increasing")
    period = meta.get("control_period_s", float(np.median(dt)))
    if np.max(np.abs(dt - period)) > 1e-6 + 1e-3 * period:
        raise SimcarError(f"log {path} has a gap or jitter in time (sample period {period} s expected)")
    return Log(columns=columns, meta=meta, path=path)


def find_logs(paths: list[str | Path]) -> list[Path]:
    """Expand folders into the .parquet files under them (sorted), keep files as given."""
    found: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found.extend(sorted(q for q in p.rglob("*.parquet") if not q.name.startswith(".")))
        elif p.exists():
            found.append(p)
        else:
            raise SimcarError(f"{p} does not exist; pass log files or folders written by `simcar collect`")
    if not found:
        raise SimcarError(f"no .parquet logs found in {', '.join(map(str, paths))}; run `simcar collect` first")
    return found


def check_finite(log: Log, names: tuple[str, ...] | list[str]) -> None:
    """Refuse NaN or inf in the named columns."""
    for name in names:
        values = log.columns[name]
        if not np.all(np.isfinite(values)):
            bad = int(np.sum(~np.isfinite(values)))
            raise SimcarError(f"log {log.path} column {name!r} holds {bad} NaN/inf value(s); "
                              "drop the log or re-collect it")


def finite_or_none(x: float) -> float | None:
    """JSON-friendly float: NaN/inf become None."""
    return float(x) if math.isfinite(x) else None
