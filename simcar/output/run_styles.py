"""One name and one colour per comparison run, for every output that shows runs: `simcar compare`'s
table and Figs 11-12, the video's cars and strip chart, the demo's strip picture and report, the
MCAP scene, from the registry of runs (simcar.output.run_registry). Keys are the run names, which each log
carries as `compare_run` in its metadata.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from simcar.output.run_registry import RUN_SPECS

RUN_LABELS = {name: spec.label for name, spec in RUN_SPECS.items() if spec.label}
"""What each run is, in words (table rows, legends, video labels): simcar.output.run_registry's."""

RUN_RGB: dict[str, tuple[int, int, int]] = {name: spec.rgb for name, spec in RUN_SPECS.items()}
"""Each run's colour, 0-255 RGB (simcar.output.run_registry's)."""

PALETTE_RGB = ((61, 139, 255), (255, 77, 77), (176, 124, 255), (46, 196, 182), (250, 250, 250), (255, 205, 60))
"""Colours of runs that are not comparison runs (a user's own logs), by position: bright on the
video's dark chart and the grey road."""


def run_name(meta: Mapping[str, Any]) -> str | None:
    """The comparison run a log's metadata names (`compare_run`), or None."""
    name = meta.get("compare_run")
    return str(name) if name else None


def run_rgb(name: str | None, index: int = 0) -> tuple[int, int, int]:
    """The colour of run `name` (0-255 RGB); a run without a known name gets PALETTE_RGB[index]."""
    if name in RUN_RGB:
        return RUN_RGB[name]
    return PALETTE_RGB[index % len(PALETTE_RGB)]


def mpl_colour(name: str | None, index: int = 0) -> tuple[float, float, float]:
    """run_rgb as matplotlib's 0-1 floats."""
    return tuple(c / 255 for c in run_rgb(name, index))
