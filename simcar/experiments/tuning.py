"""The stated rules that tune every reference, on the RFS training tracks only.

One score for every rule: over the tuning cases (each training track, at speed
scales 0.9 and 1.1 and noise seeds 1000 and 1001, none of which the training
collection uses; with a varied `[world]`, on its plants 1000 and 1001 too, which no
comparison drives), the mean of `max|e_y| / max|e_y|_ref + oscillation / oscillation_ref`
(the paper's two headline metrics, each relative to a reference run of the same
case on the same actuator); a run that does not complete scores infinity, so 2.0
means "as good as the reference". No evaluation track (`role = "evaluation"`:
the DLC, the lane change, the slalom, the crest road) is ever driven by a rule.

- Tracker rule: over TRACKER_GRID (curvature preview, feedback lookahead time and
  minimum), the setting with the lowest score, the reference of each case being the
  median over the grid's completed runs of that case. Run on the ideal actuator it gives
  the baseline tracker (frozen in config.py); run on the delayed actuator it gives
  "the tracker retuned for the delay", the cheap fix (stored per dead time in
  simcar/data/tuning/trackers.json by tools/tune_tracker.py).
- Gain rule: over a grid of eq. (5) gains, the lowest score with the learned
  compensator in the loop, the reference being the uncompensated run.
"""
from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np

from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.learn.nn.artifact import weights_sha256
from simcar.plant.tracks import builtin_names_by_role, load_track
from simcar.runtime.pools import worker_pool
from simcar.resources import data_dir

TUNING_SPEED_SCALES = (0.9, 1.1)
"""Speed scales of the tuning runs; the training collection never uses them."""
TUNING_SEEDS = (1000, 1001)
"""Noise seeds of the tuning runs; the training collection's seeds are below 1000."""
TRACKER_GRID: dict[str, tuple[float, ...]] = {
    "curvature_preview_s": (0.0, 0.1, 0.2, 0.3, 0.4),
    "lookahead_time_s": (0.5, 0.7, 1.0),
    "lookahead_min_m": (3.0, 5.0),
}
"""What a practitioner tunes in this tracker: the curvature feedforward's preview time and the
feedback lookahead Ld = max(lookahead_min_m, lookahead_time_s * v), which sets both feedback gains
(2 / Ld^2 on lateral error, 2 / Ld on heading error)."""
TRACKERS_FILE = "tuning/trackers.json"
MPC_GRID: dict[str, tuple[float, ...]] = {
    "q_heading": (0.1, 0.3, 1.0, 3.0, 10.0),
    "r_rate": (0.001, 0.003, 0.01, 0.03),
    "r_reference": (0.0001, 0.001),
}
"""What the tracker rule tunes in the MPC (`[mpc]`; q_lateral = 1 sets the scale): the heading-error
weight, the command-rate weight and the pull towards the steady-state steering."""
MPC_FILE = "tuning/mpc.json"
MPC_KP_GRID = (0.0, 0.1, 0.25, 0.5)
"""The gain rule's kp grid for eq. (5) on top of the MPC (ki = kd = 0, as the rule chose on the baseline
tracker); kp = 0 is the MPC alone, so the rule may say that learning adds nothing there."""


RESIDUAL_GAIN_GRID = (0.0, 0.25, 0.5, 0.75, 1.0)
"""The gain rule's grid for a learned actuator residual (`[mpc] actuator_residual_gain`); 0 is the
controller without it, so a residual that does harm on the training roads is switched off. (Quarter
steps since the coarser {0, 0.5, 1} missed the training roads' best, 0.75: score 1.914 against 1.925
at 1.)"""
RESIDUAL_PAIRINGS = ("mpc", "model_based")
"""The controllers a learned actuator residual goes into: the MPC and the model-based compensator."""


TUNING_PLANTS = (1000, 1001)
"""The draws a rule tunes over when the config's `[world]` is varied: plants no comparison drives (they
drive 0..N-1), so the evaluation's cars choose nothing."""


def tuning_cases(cfg: SimConfig | None = None) -> list[tuple[str, float, int, int | None]]:
    """(training track, speed scale, seed, world plant) of every tuning run: on cfg's car (plant None) when
    its `[world]` is nominal, else on each of TUNING_PLANTS of its preset."""
    plants = (None,) if cfg is None or cfg.world.preset == "nominal" else TUNING_PLANTS
    return [(name, scale, seed, plant) for name in builtin_names_by_role("training")
            for scale in TUNING_SPEED_SCALES for seed in TUNING_SEEDS for plant in plants]


def _run_case(args: tuple[SimConfig, str, float, int, int | None, Any, Any]) -> dict[str, Any]:
    from simcar.sim import simulate
    cfg, track_name, scale, seed, plant, model_dir, residual_dir = args
    run_cfg = cfg.replace("run", seed=seed)
    if plant is not None:
        run_cfg = run_cfg.replace("world", plant=plant)
    track = load_track(track_name)
    comp = None
    if model_dir is not None:
        from simcar.control.learned_model import build_learned
        comp = build_learned(model_dir, run_cfg)
    if residual_dir is not None:
        comp = model_based_with_residual(track, run_cfg, residual_dir, speed_scale=scale)
    return simulate(track, run_cfg, speed_scale=scale, compensator=comp).metrics


def model_based_with_residual(track, cfg: SimConfig, residual_dir: str | Path, speed_override_m_s: float | None = None,
                              speed_scale: float = 1.0):
    """The model-based compensator told `[mpc]`'s actuator, with the learned residual in `residual_dir` at
    `[mpc] actuator_residual_gain`."""
    from simcar.control.compensators import ModelBasedCompensator
    from simcar.control.mpc import load_residual, residual_guards, told_actuator
    told = told_actuator(cfg)
    residual = None if cfg.actuator.ideal else load_residual(str(residual_dir), told, "the actuator residual")
    guards = (None, None) if residual is None else residual_guards(residual, cfg, str(residual_dir))
    return ModelBasedCompensator(track, cfg, told, "model_based_learned_actuator", speed_override_m_s, speed_scale,
                                 residual, cfg.mpc.actuator_residual_gain, guards)


def _case_metrics(cfgs: list[SimConfig], model_dir: str | Path | None, workers: int,
                  residual_dir: str | Path | None = None) -> list[list[dict]]:
    """Metrics of every tuning case for each config (in order), run over `workers` processes; with
    `model_dir` the learned compensator is in the loop, with `residual_dir` the model-based compensator
    with that actuator residual."""
    cases = tuning_cases(cfgs[0])
    jobs = [(cfg, t, sc, seed, plant, model_dir, residual_dir) for cfg in cfgs for t, sc, seed, plant in cases]
    if workers > 1:
        with worker_pool(workers) as pool:
            flat = list(pool.map(_run_case, jobs, chunksize=4))
    else:
        flat = [_run_case(j) for j in jobs]
    n = len(cases)
    return [flat[i * n:(i + 1) * n] for i in range(len(cfgs))]


def relative_score(runs: list[dict], references: list[dict]) -> float:
    """Mean of max|e| / max|e|_ref + osc / osc_ref over the cases; inf if any run did not complete."""
    scores = []
    for m, ref in zip(runs, references):
        if m["status"] != "completed":
            return float("inf")
        scores.append(m["max_abs_lateral_error"] / ref["max_abs_lateral_error"]
                      + m["steering_oscillation"] / ref["steering_oscillation"])
    return float(np.mean(scores))


def tracker_scores(cfg: SimConfig, workers: int = 1, section: str = "control",
                   grid_axes: dict[str, tuple[float, ...]] = TRACKER_GRID) -> list[tuple[float, dict[str, float]]]:
    """(score, params) for every point of `grid_axes` (keys of `[section]`) on cfg's actuator; 2.0 = a
    median setting. The preview tracker's TRACKER_GRID by default; the MPC's: `mpc_scores`."""
    grid = [dict(zip(grid_axes, values)) for values in itertools.product(*grid_axes.values())]
    metrics = _case_metrics([cfg.replace(section, **g) for g in grid], None, workers)
    reference = []
    cases = tuning_cases(cfg)
    for case in range(len(cases)):
        done = [m[case] for m in metrics if m[case]["status"] == "completed"]
        if not done:
            raise SimcarError(f"no tracker setting of the grid completes tuning run {cases[case]} with "
                              "this actuator; the tracker rule needs settings that stay on the road")
        reference.append({k: float(np.median([d[k] for d in done]))
                          for k in ("max_abs_lateral_error", "steering_oscillation")})
    return [(relative_score(m, reference), g) for m, g in zip(metrics, grid)]


def mpc_scores(cfg: SimConfig, workers: int = 1) -> list[tuple[float, dict[str, float]]]:
    """The tracker rule over MPC_GRID, the MPC told cfg's `[mpc]` actuator model (the ideal one on the ideal
    actuator)."""
    return tracker_scores(cfg.replace("control", tracker="mpc"), workers, "mpc", MPC_GRID)


def mpc_weights(cfg: SimConfig) -> dict[str, float] | None:
    """The MPC weights the rule chose for cfg's actuator (ideal, or this dead time), from
    simcar/data/tuning/mpc.json; None when the table has no entry (tools/tune_mpc.py adds one)."""
    table = stored_table(MPC_FILE, cfg)
    if table is None:
        return None
    key = "ideal" if cfg.actuator.ideal else f"{cfg.actuator.dead_time_s:g}"
    return table.get("weights", {}).get(key, {}).get("params")


def mpc_compensator_gains(cfg: SimConfig, model_dir: str | Path) -> dict[str, float] | None:
    """The eq. (5) gains the gain rule chose for the learned compensator on top of the MPC (mpc.json), for
    cfg's plant and dead time, when they were chosen for the model in `model_dir` (the same weights); None
    where the rule did not score that model there (the caller keeps `[compensator]`'s)."""
    entry = _stored_gains_of(cfg, "compensator_gains", model_dir)
    return None if entry is None else {k: entry[k] for k in ("kp", "ki", "kd")}


def choose_tracker(cfg: SimConfig, workers: int = 1) -> dict[str, Any]:
    """The tracker rule's choice on cfg's actuator: {params, score}."""
    score, params = min(tracker_scores(cfg, workers), key=lambda sp: (sp[0], sorted(sp[1].items())))
    return {"params": params, "score": score}


def retuned_tracker_params(cfg: SimConfig) -> dict[str, float] | None:
    """The tracker retuned for cfg's dead time, from simcar/data/tuning/trackers.json; None when
    the table has no entry for it (tools/tune_tracker.py adds one)."""
    table = stored_table(TRACKERS_FILE, cfg)
    if table is None:
        return None
    return table.get("retuned", {}).get(f"{cfg.actuator.dead_time_s:g}", {}).get("params")


def table_path(name: str, cfg: SimConfig) -> Path:
    """Where the tuning table `name` (TRACKERS_FILE, MPC_FILE) for cfg's sensors lives: the file itself with
    ideal sensors, `tuning/NAME_PRESET.json` for another preset (the rules tuned in that world)."""
    if cfg.sensors.preset == "ideal":
        return data_dir() / name
    stem = Path(name)
    return data_dir() / stem.with_name(f"{stem.stem}_{cfg.sensors.preset}{stem.suffix}")


def stored_table(name: str, cfg: SimConfig) -> dict[str, Any] | None:
    """A tuning table of simcar/data/ (TRACKERS_FILE, MPC_FILE) when it was made for cfg's plant and sensors,
    else None (table_miss says why)."""
    path = table_path(name, cfg)
    if not path.exists():
        return None
    table = json.loads(path.read_text())
    return table if not key_differences(table.get("plant", {}), plant_key(cfg)) else None


def table_miss(name: str, cfg: SimConfig) -> str:
    """Why the tuning table `name` does not apply to cfg, in words (the first fields that differ)."""
    path = table_path(name, cfg)
    if not path.exists():
        return f"there is no {path.name}"
    diffs = key_differences(json.loads(path.read_text()).get("plant", {}), plant_key(cfg))
    return f"{path.name} was tuned with " + ", ".join(diffs[:3]) + (" ..." if len(diffs) > 3 else "")


def key_differences(stored: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """The named fields where a table's key and cfg's differ, as "section.field = stored (this run: value)".
    A field the stored key lacks (one added since) matches at its default value; a section it lacks
    (not part of what was tuned) must be absent from cfg's key too."""
    defaults = SimConfig().to_dict()
    out = []
    for section in dict.fromkeys([*stored, *current]):
        if section not in stored or section not in current:
            out.append(f"{section} {'absent' if section not in stored else 'present'} "
                       f"(this run: {'present' if section in current else 'absent'})")
            continue
        mine, theirs = current[section], stored[section]
        for field in dict.fromkeys([*theirs, *mine]):
            default = defaults.get(section, {}).get(field)
            was, now = theirs.get(field, default), mine.get(field, default)
            if was != now:
                out.append(f"{section}.{field} = {was} (this run: {now})")
    return out


def plant_key(cfg: SimConfig) -> dict[str, Any]:
    """What the stored tuning depends on besides the dead time: the vehicle and the rest of the actuator
    (not its FIFO's `substeps`, a numerical setting that follows the physics rate)."""
    actuator = {k: v for k, v in cfg.to_dict()["actuator"].items() if k not in ("dead_time_s", "ideal", "substeps")}
    key = {"vehicle": cfg.to_dict()["vehicle"], "actuator": actuator}
    if cfg.control.understeer_feedforward:   # another tracker: what was tuned without it does not apply
        key["control"] = {"understeer_feedforward": True}
    if cfg.sensors.preset != "ideal":   # what the controllers saw while the rule tuned them
        key["sensors"] = cfg.to_dict()["sensors"]
    return key


def gain_scores(model_dir: str | Path, cfg: SimConfig, kp: tuple[float, ...], ki: tuple[float, ...],
                kd: tuple[float, ...], workers: int = 1) -> list[tuple[float, float, float, float]]:
    """(score, kp, ki, kd) for every grid point; 2.0 means no change against the uncompensated run."""
    grid = list(itertools.product(kp, ki, kd))
    baseline = _case_metrics([cfg], None, workers)[0]
    runs = _case_metrics([cfg.replace("compensator", kp=p, ki=i, kd=d) for p, i, d in grid], model_dir, workers)
    return [(relative_score(m, baseline), p, i, d) for m, (p, i, d) in zip(runs, grid)]


def residual_gain_scores(cfg: SimConfig, residual_dir: str | Path, pairing: str,
                         workers: int = 1) -> list[tuple[float, float]]:
    """(score, gain) of the learned actuator residual in `residual_dir` at each RESIDUAL_GAIN_GRID gain, in
    the MPC (`pairing` "mpc": cfg's tracker set to it) or the model-based compensator ("model_based", on
    cfg's tracker); the reference is gain 0 (the controller without it), so 2.0 means no change."""
    if pairing == "mpc":
        base, comp_dir = cfg.replace("control", tracker="mpc").replace("mpc", actuator_residual_model=str(residual_dir)), None
    else:
        base, comp_dir = cfg, residual_dir
    runs = _case_metrics([base.replace("mpc", actuator_residual_gain=g) for g in RESIDUAL_GAIN_GRID], None, workers,
                         comp_dir)
    return [(relative_score(m, runs[0]), g) for m, g in zip(runs, RESIDUAL_GAIN_GRID)]


def stored_residual_gain(cfg: SimConfig, pairing: str, residual_dir: str | Path) -> float | None:
    """The residual gain the rule chose for `pairing` on cfg's plant and dead time (mpc.json), when it was
    chosen for the residual in `residual_dir` (the same weights); None where the rule did not score that
    residual there (the caller keeps `[mpc] actuator_residual_gain`)."""
    entry = _stored_gains_of(cfg, "residual_gains", residual_dir)
    return None if entry is None or pairing not in entry else float(entry[pairing]["gain"])


def _stored_gains_of(cfg: SimConfig, key: str, model_dir: str | Path) -> dict[str, Any] | None:
    """mpc.json's `key` entry of gains when the gain rule chose them on cfg's plant, at cfg's dead time,
    for the model whose weights are in `model_dir`; else None."""
    entry = (stored_table(MPC_FILE, cfg) or {}).get(key, {})
    if cfg.actuator.ideal or entry.get("dead_time_s") != cfg.actuator.dead_time_s:
        return None
    return entry if entry.get("model_weights_sha256") == weights_sha256(model_dir) else None


def choose_gains(model_dir: str | Path, cfg: SimConfig, kp: tuple[float, ...], ki: tuple[float, ...],
                 kd: tuple[float, ...], workers: int = 1) -> dict[str, float]:
    """The grid point with the lowest score, as {kp, ki, kd, score}."""
    score, p, i, d = min(gain_scores(model_dir, cfg, kp, ki, kd, workers))
    return {"kp": p, "ki": i, "kd": d, "score": score}
