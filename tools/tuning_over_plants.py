"""Does the tracker rule choose differently over varied cars? The rule of simcar/experiments/tuning.py for the
tracker retuned for the delay (TRACKER_GRID) and for the delayed MPC's weights (MPC_GRID), run on the training
roads over the `everyday` plants 1000 and 1001 (TUNING_PLANTS: draws no comparison drives), against the
choice stored for the nominal car (simcar/data/tuning/trackers_rtk_ins.json, mpc_rtk_ins.json).

Per rule: the choice over the draws and its score, the stored choice's score and rank over the same draws,
and the stored choice's score on the nominal car. Writes runs/tuning_over_plants/<rule>.json and, once a
rule has run, docs/studies/2026-12-21-tuning-over-plants.md (with the rules run so far).
Run: `.venv/bin/python tools/tuning_over_plants.py --rule tracker|mpc [--world everyday] [--workers 2]`
(9 and 18 min on 2 cores of an AMD EPYC; `--render-only` rewrites the study from the stored JSON).
"""
import argparse
import json
import platform
from pathlib import Path

from simcar.config import WORLD_PRESETS, SimConfig
from simcar.experiments.tuning import (MPC_FILE, TRACKERS_FILE, TUNING_PLANTS, mpc_scores, stored_table,
                                       tracker_scores, tuning_cases)
from simcar.output.atomic import atomic_write_text
from simcar.output.json_format import write_json
from simcar.runtime.machine import cpu_model

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "runs" / "tuning_over_plants"
STUDY = ROOT / "docs" / "studies" / "2026-12-21-tuning-over-plants.md"
RULES = ("tracker", "mpc")


def stored_choice(rule: str, cfg: SimConfig) -> dict:
    """The nominal car's stored choice and score for `rule` at cfg's dead time."""
    dead = f"{cfg.actuator.dead_time_s:g}"
    if rule == "tracker":
        return stored_table(TRACKERS_FILE, cfg)["retuned"][dead]
    return stored_table(MPC_FILE, cfg)["weights"][dead]


def run_rule(rule: str, world: str, workers: int) -> dict:
    cfg = SimConfig()
    varied = cfg.replace("world", preset=world)
    scores = tracker_scores(varied, workers) if rule == "tracker" else mpc_scores(varied, workers)
    ranked = sorted(scores, key=lambda sp: (sp[0], sorted(sp[1].items())))
    stored = stored_choice(rule, cfg)
    rank = next(i for i, (_, g) in enumerate(ranked) if g == stored["params"])
    return {"rule": rule, "world": world, "plants": list(TUNING_PLANTS), "cases": len(tuning_cases(varied)),
            "choice": ranked[0][1], "choice_score": ranked[0][0], "stored": stored["params"],
            "stored_score_nominal": stored["score"], "stored_score_here": ranked[rank][0], "stored_rank": rank + 1,
            "grid_points": len(ranked), "grid": [{"score": s, **g} for s, g in ranked]}


def study_markdown(results: dict) -> str:
    """The study page from the results of the rules run so far (at least one)."""
    ran = [rule for rule in RULES if rule in results]
    world = results[ran[0]]["world"]
    lines = ["# The tracker rule over varied cars", "",
             "Every reference in simcar is tuned by one stated rule on the training roads (simcar/experiments/"
             "tuning.py). Its stored choices were made on the nominal car. This study runs the same rule over "
             f"{world} plants {', '.join(map(str, TUNING_PLANTS))} (draws no comparison "
             "drives; each case of the rule on each plant) and asks whether the choice moves.", "",
             "Made by " + " and ".join(f"`tools/tuning_over_plants.py --rule {r}`" for r in ran) + f" on {cpu_model()} "
             f"({platform.python_version()}); the default world's sensors, dead time 0.15 s. A score of 2.0 is "
             "as good as the grid's median setting (each case against the median of that case).", "",
             "| rule | cases | choice over the plants (score) | stored choice for the nominal car | its score "
             "here (rank of the grid) | its score on the nominal car |", "|---|---|---|---|---|---|"]
    names = {"tracker": "tracker retuned for the delay", "mpc": "MPC weights (delayed, told the identified model)"}
    for rule in ran:
        r = results[rule]
        lines.append(f"| {names[rule]} | {r['cases']} | {_params(r['choice'])} ({r['choice_score']:.3f}) | "
                     f"{_params(r['stored'])} | {r['stored_score_here']:.3f} ({r['stored_rank']} of "
                     f"{r['grid_points']}) | {r['stored_score_nominal']:.3f} |")
    lines.append("")
    for rule in ran:
        moved = results[rule]["choice"] != results[rule]["stored"]
        lines.append(f"- {names[rule]}: " + ("the choice moves with the cars (see its row)." if moved else
                                             "the same choice over the varied cars as on the nominal car."))
    for rule in RULES:
        if rule not in ran:
            lines.append(f"- {names[rule]}: not run yet (`--rule {rule}`).")
    return "\n".join(lines + [""])


def _params(p: dict) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in p.items())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rule", choices=RULES)
    parser.add_argument("--world", choices=[w for w in WORLD_PRESETS if w != "nominal"], default="everyday")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--render-only", action="store_true", help="rewrite the study from runs/tuning_over_plants/")
    args = parser.parse_args()
    if not args.render_only:
        if args.rule is None:
            parser.error("give --rule tracker or --rule mpc (or --render-only)")
        result = run_rule(args.rule, args.world, args.workers)
        write_json(OUT / f"{args.rule}.json", result)
        print(json.dumps({k: v for k, v in result.items() if k != "grid"}, indent=1))
    results = {rule: json.loads((OUT / f"{rule}.json").read_text()) for rule in RULES if (OUT / f"{rule}.json").exists()}
    if results:
        atomic_write_text(STUDY, study_markdown(results))
        print(f"wrote {STUDY}")


if __name__ == "__main__":
    main()
