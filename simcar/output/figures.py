"""Figures without pyplot's global state, saved atomically as PNG."""
from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from simcar.output.atomic import atomic_write


def new_figure(width_in: float = 8.0, height_in: float = 4.5) -> Figure:
    """A Figure with an Agg canvas (no display needed)."""
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Write `fig` to `path` (PNG) through a temporary file and rename."""
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))
