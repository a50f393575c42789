"""One name and one colour per comparison run, for every output that shows runs: `simcar compare`'s
table and Figs 11-12, the video's cars and strip chart, the demo's strip picture and report, the
MCAP scene. Keys are the run names of `simcar compare` (its RUNS, the paper-faithful run and the
plug-ins), which each log carries as `compare_run` in its metadata.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

RUN_LABELS = {"no_delay": "no delay (baseline tracker, ideal actuator)",
              "eps_no_dead_time": "EPS without dead time (baseline tracker)", "baseline": "delayed baseline",
              "retuned_no_delay": "tracker retuned for the delay, ideal actuator",
              "retuned": "delayed, tracker retuned for the delay", "learned": "delayed + learned compensator",
              "learned_arx": "delayed + compensator on a linear ARX predictor",
              "learned_adaptive": "delayed + learned compensator, adapting online",
              "mpc_learned_adaptive": "delayed, MPC + learned compensator, adapting online",
              "model_based_dead_time": "delayed + model-based compensator told the dead time",
              "model_based": "delayed + model-based compensator told the identified actuator",
              "model_based_learned_actuator": "delayed + model-based compensator with a learned actuator residual",
              "mpc_no_delay": "MPC, ideal actuator", "mpc": "delayed, MPC told the identified actuator",
              "mpc_reidentified": "delayed, MPC re-identified on this plant",
              "mpc_adaptive": "delayed, MPC adapting its car and actuator model online",
              "mpc_adaptive_learned": "delayed, MPC adapting online + learned compensator, adapting online",
              "mpc_learned_actuator": "delayed, MPC with a learned actuator residual",
              "mpc_learned": "delayed, MPC + learned compensator",
              "learned_paper": "delayed + learned, paper-faithful (swa, torque, vx)"}
"""What each run is, in words (table rows, legends, video labels)."""

RUN_RGB: dict[str, tuple[int, int, int]] = {
    "no_delay": (127, 127, 127), "eps_no_dead_time": (199, 199, 199),
    "baseline": (214, 39, 40),
    "retuned_no_delay": (255, 187, 120), "retuned": (255, 127, 14),
    "learned": (31, 119, 180), "learned_paper": (174, 199, 232), "learned_arx": (23, 76, 120),
    "model_based_dead_time": (152, 223, 138), "model_based": (44, 160, 44),
    "model_based_learned_actuator": (0, 100, 0),
    "mpc_no_delay": (197, 176, 213), "mpc": (148, 103, 189), "mpc_reidentified": (99, 58, 138),
    "mpc_learned_actuator": (188, 189, 34), "mpc_learned": (23, 190, 207),
    "learned_adaptive": (57, 59, 121), "mpc_learned_adaptive": (107, 174, 214),
    "mpc_adaptive": (123, 65, 115), "mpc_adaptive_learned": (206, 109, 189),
    "plugin": (227, 119, 194), "tracker_plugin": (140, 86, 75),
}
"""Each run's colour, 0-255 RGB (matplotlib's tab10/tab20: the delayed baseline red, the learned
compensator blue, a reference's ideal-actuator run the light shade of its colour)."""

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
