"""Figures without pyplot's global state, saved atomically as PNG."""
from __future__ import annotations

import os
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from simcar.errors import SimcarError


def new_figure(width_in: float = 8.0, height_in: float = 4.5) -> Figure:
    """A Figure with an Agg canvas (no display needed)."""
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Write `fig` to `path` (PNG) through a temporary file and rename."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SimcarError(f"cannot create folder {path.parent} ({exc.strerror}); choose a writable --out") from None
    tmp = path.parent / f".{path.name}.{os.getpid()}.tmp"
    try:
        fig.savefig(tmp, format="png", dpi=dpi)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise SimcarError(f"cannot write {path} ({exc.strerror}); choose a writable --out") from None
    return path
