"""Where learning and adaptation pay, per world preset: every learned or adaptive row of `simcar compare`
against the identified-model MPC (its change of the median max error and oscillation, a figure), and the
do-no-harm rule on every evaluation road and preset (each variant's medians over plants and seeds against
the controller it is added to: at most +5 % max error and +10 % oscillation).

Reads the compare.json of comparisons already run (each made by the command in docs/results.md):
`--dlc NOMINAL EVERYDAY ADVERSE` (the DLC on the three presets), and `--roads DIR ...` (folders named
<preset>_<road>, the other evaluation roads). Writes docs/studies/2026-12-21-learning-vs-mpc.md and its figure.
Run: `.venv/bin/python tools/learning_vs_mpc.py --dlc runs/results/dlc runs/everyday runs/adverse
--roads runs/roads/*`
"""
import argparse
import json
from pathlib import Path

import numpy as np

from simcar.experiments.compare import RUNS
from simcar.output.atomic import atomic_write_text
from simcar.output.figures import new_figure, save_figure
from simcar.output.run_styles import RUN_LABELS, mpl_colour

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "studies" / "2026-12-21-learning-vs-mpc.md"
PRESETS = ("nominal", "everyday", "adverse")
ADDED_TO = {"learned": "baseline", "learned_adaptive": "baseline", "learned_arx": "baseline",
            "mpc_reidentified": "mpc", "mpc_adaptive": "mpc", "mpc_learned_actuator": "mpc", "mpc_learned": "mpc",
            "mpc_learned_adaptive": "mpc", "mpc_adaptive_learned": "mpc"}
"""Each learned or adaptive row and the controller it is added to (the do-no-harm reference)."""
BOUNDS = {"max_abs_lateral_error": 5.0, "steering_oscillation": 10.0}
METRICS = ("max_abs_lateral_error", "steering_oscillation")


def medians(folder: Path) -> dict:
    return json.loads((folder / "compare.json").read_text())["median"]


def change(m: dict, name: str, ref: str, key: str) -> float:
    return 100.0 * (m[name][key]["median"] / m[ref][key]["median"] - 1.0)


def harm(m: dict, name: str) -> str:
    ref = ADDED_TO[name]
    out = [f"{change(m, name, ref, k):+.1f} %" + (" **harm**" if change(m, name, ref, k) > BOUNDS[k] else "")
           for k in METRICS]
    return " / ".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dlc", nargs=3, required=True, metavar=("NOMINAL", "EVERYDAY", "ADVERSE"))
    parser.add_argument("--roads", nargs="*", default=[])
    args = parser.parse_args()
    dlc = {preset: medians(Path(d)) for preset, d in zip(PRESETS, args.dlc)}
    variants = [n for n in ADDED_TO if all(n in m for m in dlc.values())]
    lines = ["# Where learning and adaptation pay, per world preset (2026-12-21)", "",
             "The DLC in the default world (rtk_ins sensors and estimator): `nominal` over seeds 0-9, `everyday` "
             "and `adverse` over 20 plants x seeds 0-9. Each cell: the row's median max error (m) / oscillation "
             "(rad/s), and for the MPC's learned and adaptive variants their change against the identified-model "
             "MPC's medians. Made by "
             "`.venv/bin/python tools/learning_vs_mpc.py` from the comparisons of docs/results.md.", "",
             "| run | " + " | ".join(PRESETS) + " |", "|---|" + "---|" * len(PRESETS)]
    every = [n for n in RUNS if all(n in m for m in dlc.values())]
    for name in every:
        cells = []
        for preset in PRESETS:
            m = dlc[preset]
            cell = f"{m[name]['max_abs_lateral_error']['median']:.3f} / {m[name]['steering_oscillation']['median']:.3f}"
            if ADDED_TO.get(name) == "mpc":
                cell += (f" ({change(m, name, 'mpc', METRICS[0]):+.0f} % / "
                         f"{change(m, name, 'mpc', METRICS[1]):+.1f} %)")
            cells.append(cell)
        lines.append(f"| {RUN_LABELS[name]} | " + " | ".join(cells) + " |")
    off = [n for n in variants if ADDED_TO[n] == "mpc" and all(
        dlc[p][n][k]["median"] == dlc[p]["mpc"][k]["median"] for p in PRESETS for k in METRICS)]
    if off:
        lines += ["", "Rows the same as the MPC's (" + ", ".join(f"`{n}`" for n in off) + ") carry learned terms the "
                  "gain rule switched off on the training roads (eq. (5) kp 0, the residual's gain 0)."]
    lines += ["", "## Do no harm", "",
              "Each row against the controller it is added to (the learned compensators: the delayed baseline; "
              "the MPC's variants: the MPC), change of the medians over plants and seeds of max error / "
              "oscillation; harm past +5 % / +10 %.", "",
              "| road, preset | " + " | ".join(RUN_LABELS[n] for n in variants) + " |",
              "|---|" + "---|" * len(variants)]
    cases = [("dlc", preset, dlc[preset]) for preset in PRESETS]
    for folder in sorted(args.roads):
        preset, _, road = Path(folder).name.partition("_")
        if preset in PRESETS and (Path(folder) / "compare.json").is_file():   # <preset>_<road> comparisons only
            cases.append((road, preset, medians(Path(folder))))
    for road, preset, m in cases:
        lines.append(f"| {road}, {preset} | " + " | ".join(harm(m, n) if n in m and ADDED_TO[n] in m else ""
                                                          for n in variants) + " |")
    fig = new_figure(11, 5.0)
    axes = fig.subplots(1, 2)
    x = np.arange(len(PRESETS))
    on_mpc = [n for n in variants if ADDED_TO[n] == "mpc"]   # the baseline's compensators are 2-9x the MPC's error
    width = 0.8 / max(len(on_mpc), 1)
    for k, name in enumerate(on_mpc):
        for ax, key in zip(axes, METRICS):
            values = [change(dlc[p], name, "mpc", key) for p in PRESETS]
            ax.bar(x + (k - (len(on_mpc) - 1) / 2) * width, values, width, color=mpl_colour(name, k),
                   label=RUN_LABELS[name])
    for ax, title in zip(axes, ("max lateral error", "steering oscillation")):
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(x, PRESETS)
        ax.set(ylabel="change of the median against the MPC's (%)", title=title)
        ax.grid(alpha=0.3, axis="y")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="outside lower center", ncol=2)
    png = save_figure(fig, OUT.with_suffix(".png"))
    lines += ["", f"![each variant's change against the MPC per preset]({png.name})", "",
              "The other evaluation roads (about 5 minutes on 2 cores of an AMD EPYC), then this page:", "", "```sh",
              "for road in iso_lane_change slalom crest_road; do",
              "  .venv/bin/simcar compare --track $road --seeds 0-9 --workers 2 "
              "--runs baseline,learned,learned_adaptive,mpc,mpc_adaptive --out runs/roads/nominal_$road",
              "  for w in everyday adverse; do",
              "    .venv/bin/simcar compare --track $road --world $w --plants 4 --seeds 0-9 --workers 2 "
              "--runs baseline,mpc,mpc_adaptive --out runs/roads/${w}_$road",
              "  done",
              "done",
              ".venv/bin/python tools/learning_vs_mpc.py --dlc runs/results/dlc runs/everyday runs/adverse "
              "--roads runs/roads/*", "```", ""]
    text = "\n".join(lines)
    atomic_write_text(OUT, text)
    print(text)


if __name__ == "__main__":
    main()
