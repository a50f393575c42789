"""The one JSON writer: strict JSON (NaN and inf become null; NumPy values, arrays and paths become
plain ones) for every JSON file, printed `--json` line and log's metadata.

Summaries people read (compare.json, `--json` output) round floats to 6 significant digits, where
`12.200000000000001` is noise; files that programs read back (manifests, model.json, analysis
results) keep full precision (`digits=None`).
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from simcar.output.atomic import atomic_write_text

SIGNIFICANT_DIGITS = 6


def rounded(obj: Any, digits: int | None = SIGNIFICANT_DIGITS) -> Any:
    """The same structure as plain JSON types: floats rounded to `digits` significant digits (None:
    full precision), NaN/inf as None, NumPy scalars as Python ones, paths as text."""
    if isinstance(obj, dict):
        return {k: rounded(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [rounded(v, digits) for v in obj]
    if isinstance(obj, np.ndarray):
        return rounded(obj.tolist(), digits)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        if not math.isfinite(x):
            return None
        return x if digits is None else float(f"{x:.{digits}g}")
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(obj: Any, indent: int | None = None, digits: int | None = SIGNIFICANT_DIGITS) -> str:
    """Strict JSON of `obj`, floats rounded to `digits` significant digits (None: full precision)."""
    return json.dumps(rounded(obj, digits), indent=indent, allow_nan=False)


def write_json(path: str | Path, obj: Any, digits: int | None = None, indent: int | None = 1) -> Path:
    """Write `obj` as strict JSON (a final newline) by temporary file and rename; full precision unless
    `digits` is given."""
    return atomic_write_text(path, dumps(obj, indent=indent, digits=digits) + "\n")
