"""The sweep's summary: aggregate over cells, sweep.md (with a table per varied parameter) and the heat map."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from simcar.experiments.compare import METRIC_KEYS
from simcar.output.figures import new_figure, save_figure
from simcar.output.run_registry import RUN_SPECS

UNSTABLE_STATUSES = ("off_road", "rolled_over", "stalled", "timeout")


REFERENCES = ("retuned", "learned", "model_based", "mpc", "mpc_learned")
"""The delayed runs judged against the baseline in every cell: the tracker retuned for the delay
(the cheap fix), the two compensators, the delay-aware MPC told the identified actuator, and the
MPC with the learned compensator on top."""
SHORT = {name: RUN_SPECS[name].short for name in REFERENCES}
"""Each reference's name in the narrow tables (the registry's)."""


def _num(x: Any) -> float:
    return math.nan if x is None else float(x)


def aggregate(cells: list[dict[str, Any]]) -> dict[str, Any]:
    """Median and worst case over the (finished) cells of each of REFERENCES."""
    out: dict[str, Any] = {"cells": len(cells)}
    for name in REFERENCES:
        if not all(name in c["summary"] for c in cells):
            continue
        agg: dict[str, Any] = {}
        for key in METRIC_KEYS:
            ch = np.array([_num(c["summary"][name]["change_percent"][key]) for c in cells], float)
            agg[f"{key}_change_percent"] = {"median": float(np.nanmedian(ch)), "worst": float(np.nanmax(ch))}
        gc = np.array([_num(c["summary"][name].get("gap_closure_percent", {}).get("max_abs_lateral_error"))
                       for c in cells], float)
        agg["gap_closure_max_error"] = {"median": float(np.nanmedian(gc)), "worst": float(np.nanmin(gc))}
        agg["unstable_runs"] = sum(c["summary"][name]["status"] in UNSTABLE_STATUSES for c in cells)
        agg["cells_more_than_5pct_worse_max_error"] = int(np.sum(
            np.array([_num(c["summary"][name]["change_percent"]["max_abs_lateral_error"]) for c in cells]) > 5.0))
        out[name] = agg
    out["baseline_unstable_runs"] = sum(c["summary"]["baseline"]["status"] in UNSTABLE_STATUSES for c in cells)
    out["no_delay_unstable_runs"] = sum(c["summary"]["no_delay"]["status"] in UNSTABLE_STATUSES for c in cells)
    return out


def _learned_change(c: dict[str, Any]) -> float:
    return _num(c["summary"]["learned"]["change_percent"]["max_abs_lateral_error"])


def parameter_table(cells: list[dict[str, Any]], name: str, values: list[Any]) -> list[str]:
    """One row per value of a varied parameter: max-error change (median / worst) over every other axis."""
    heads = " | ".join(f"{SHORT[r]} (median / worst)" for r in REFERENCES)
    lines = [f"**{name}**", "", f"| value | cells | {heads} | unstable compensated runs |",
             "|---|---|" + "---|" * len(REFERENCES) + "---|"]
    for value in values:
        sub = [c for c in cells if c["params"].get(name) == value]
        if not sub:
            continue
        row = []
        for comp in REFERENCES:
            ch = np.array([_num(c["summary"].get(comp, {}).get("change_percent", {}).get("max_abs_lateral_error"))
                           for c in sub])
            row.append(f"{np.nanmedian(ch):+.1f} % / {np.nanmax(ch):+.1f} %")
        unstable = sum(c["summary"][comp]["status"] in UNSTABLE_STATUSES for c in sub
                       for comp in REFERENCES if comp != "retuned" and comp in c["summary"])
        shown = f"{value:g}" if isinstance(value, float) else f"{value}"
        lines.append(f"| {shown} | {len(sub)} | {' | '.join(row)} | {unstable} |")
    return lines + [""]


def _plants_text(result: dict[str, Any]) -> str:
    """' x N <preset> plants' when the cells drive drawn plants (a sweep without them: '')."""
    world = result.get("world", "nominal")
    return "" if world == "nominal" else (f" x {result['plants']} {world} plants (collections, models and gains on "
                                          "the config's car)")


def markdown(result: dict[str, Any]) -> str:
    agg, cells = result["aggregate"], result["cells"]
    ok = [c for c in cells if "summary" in c]
    axes = "; ".join(f"{k} {v}" for k, v in result["axes"].items()) or "no plant axes"
    lines = ["## Sweep", "",
             f"{len(cells)} cells ({len(cells) - len(ok)} failed): {axes} x speed {result['speeds_kmh']} km/h x "
             f"{result['seeds']} seeds x tracks {', '.join(result['tracks'])}{_plants_text(result)}; one model "
             "trained per plant variant.",
             ""]
    if not ok:
        return "\n".join(lines + ["No cell finished."])
    lines += ["| compensator | max error change (median / worst) | oscillation change (median / worst) | "
              "gap closure, max error (median / worst) | unstable runs | cells > 5 % worse |",
              "|---|---|---|---|---|---|"]
    for name in REFERENCES:
        if name not in agg:
            continue
        a = agg[name]
        me, osc, gc = a["max_abs_lateral_error_change_percent"], a["steering_oscillation_change_percent"], \
            a["gap_closure_max_error"]
        lines.append(f"| {name} | {me['median']:+.1f} % / {me['worst']:+.1f} % | {osc['median']:+.1f} % / "
                     f"{osc['worst']:+.1f} % | {gc['median']:.0f} % / {gc['worst']:.0f} % | "
                     f"{a['unstable_runs']} | {a['cells_more_than_5pct_worse_max_error']} |")
    kp = {tuple(sorted(c["params"].items())): c["gains"]["kp"] for c in ok}
    lines += ["", "kp chosen per plant variant on the RFS tracks: "
              + ", ".join(f"{', '.join(f'{k} {v:g}' for k, v in p) or 'default'}: {g:g}" for p, g in kp.items())
              + "."]
    lines += ["", f"Baseline runs off the road or otherwise unstable: {agg['baseline_unstable_runs']}; "
              f"no-delay runs: {agg['no_delay_unstable_runs']}.", ""]
    for name, values in result["axes"].items():
        lines += parameter_table(ok, name, values)
    lines += ["Per cell (median over seeds and other axes), learned compensator, change of max |lateral error| "
              "vs baseline:", ""]
    for track in result["tracks"]:
        lines += [f"**{track}**", "", "| dead time (s) | " + " | ".join(f"{v:g} km/h" for v in result["speeds_kmh"])
                  + " |", "|---" * (len(result["speeds_kmh"]) + 1) + "|"]
        grid = _grid(ok, track, result["dead_times_s"], result["speeds_kmh"])
        for d, row in zip(result["dead_times_s"], grid):
            lines.append(f"| {d:g} | " + " | ".join(f"{v:+.1f} %" for v in row) + " |")
        lines.append("")
    failed = [c for c in cells if "error" in c]
    if failed:
        lines += ["Failed cells:", ""] + [f"- {c['key']}: {c['error']}" for c in failed] + [""]
    return "\n".join(lines)


def _grid(cells, track, dead_times, speeds) -> np.ndarray:
    grid = np.full((len(dead_times), len(speeds)), np.nan)
    for i, d in enumerate(dead_times):
        for j, v in enumerate(speeds):
            vals = [_learned_change(c) for c in cells
                    if c["track"] == track and c["dead_time_s"] == d and c["speed_kmh"] == v]
            if vals:
                grid[i, j] = float(np.median(vals))
    return grid


def plot_heatmap(result: dict[str, Any], path: Path) -> Path:
    tracks, ok = result["tracks"], [c for c in result["cells"] if "summary" in c]
    fig = new_figure(4.2 * len(tracks), 3.8)
    axes = np.atleast_1d(fig.subplots(1, len(tracks)))
    for ax, track in zip(axes, tracks):
        grid = _grid(ok, track, result["dead_times_s"], result["speeds_kmh"])
        im = ax.imshow(grid, cmap="RdYlGn_r", vmin=-100, vmax=100, aspect="auto", origin="lower")
        for i in range(grid.shape[0]):
            for j in range(grid.shape[1]):
                ax.text(j, i, f"{grid[i, j]:+.0f}%", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(result["speeds_kmh"])), [f"{v:g}" for v in result["speeds_kmh"]])
        ax.set_yticks(range(len(result["dead_times_s"])), [f"{d:g}" for d in result["dead_times_s"]])
        ax.set(xlabel="speed (km/h)", ylabel="dead time (s)", title=f"{Path(track).stem}: max error change, learned")
    fig.colorbar(im, ax=list(axes), label="% vs delayed baseline")
    return save_figure(fig, path)
