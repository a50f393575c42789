"""The `simcar` command: one sub-command per pipeline stage, nothing else.

Each sub-command's work lives in its own module; this file only declares the
arguments, imports the module lazily (so `simcar --help` is instant) and turns
a SimcarError into one line on stderr with exit status 2.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

from simcar import __version__
from simcar.errors import SimcarError

EPILOG = "Paper: Wang, Shi, Zou, Xin, Chan, 'A Data Driven Method of Feedforward Compensator Optimization " \
         "for Autonomous Vehicle Control'. Each sub-command has its own --help."


class _Parser(argparse.ArgumentParser):
    """argparse, except that a usage error is one line on stderr (exit 2) like every simcar error."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}; see `{self.prog} --help`\n")


def _common_run_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE.toml", help="TOML file overriding default parameters "
                   "(tables [vehicle] [actuator] [control] [compensator] [run])")
    p.add_argument("--seed", type=int, default=0, help="seed of every random stream (default 0)")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="simcar", epilog=EPILOG,
        description="Delayed steering, path tracking and a learned feedforward compensator on a simulated "
                    "Lincoln MKZ (PyBullet).")
    parser.add_argument("--version", action="version", version=f"simcar {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("collect", help="drive the RFS tracks and log every signal the paper used",
                       description="Drive the Richmond Field Station tracks at varied speeds and noise seeds with "
                                   "the delayed actuator; write one Parquet log per run and manifest.json.")
    p.add_argument("--tracks", nargs="+", metavar="TRACK",
                   help="track names or files (default: the training roads rfs_straight rfs_uturn rfs_slope "
                        "rfs_esses)")
    p.add_argument("--runs", type=int, default=None, metavar="N",
                   help="training/validation runs per track, each at another speed and seed (default: as many "
                        "as --minutes needs); 2 held-out test runs per track come on top")
    p.add_argument("--minutes", type=float, default=None, metavar="M",
                   help="training/validation driving time in minutes (default 27: about 34 000 samples)")
    p.add_argument("--test-runs", type=int, default=2, metavar="N",
                   help="held-out test runs per track, at speed scales 0.85 / 1.25 and seeds no other run has "
                        "(default 2)")
    p.add_argument("--out", default="data/collect", metavar="DIR", help="output folder (default data/collect)")
    p.add_argument("--workers", type=int, default=1, metavar="K", help="parallel processes (default 1)")
    p.add_argument("--no-delay", action="store_true", help="collect with the ideal actuator")
    p.add_argument("--resume", action="store_true", help="keep complete runs already in DIR and do the rest")
    p.add_argument("--force", action="store_true", help="replace a DIR that already holds a collection")
    _common_run_args(p)

    p = sub.add_parser("drive", help="one run on one track; prints tracking metrics",
                       description="Drive one track once and print max/RMS lateral error, steering oscillation, "
                                   "duration and status. --compensate puts the learned feedforward compensator "
                                   "in the loop; with --no-delay as well it measures what the compensator does "
                                   "to an ideal actuator.")
    p.add_argument("--track", required=True, help="built-in name (dlc, rfs_straight, rfs_uturn, rfs_slope) "
                   "or a .toml / .csv file")
    p.add_argument("--no-delay", action="store_true", help="ideal actuator: no dead time, lag or noise")
    p.add_argument("--speed", type=float, metavar="KMH", help="constant target speed instead of the track's")
    p.add_argument("--compensate", action="store_true", help="learned feedforward compensator in the loop")
    p.add_argument("--model", metavar="DIR", help="model directory for --compensate (default: the committed one)")
    p.add_argument("--paper", action="store_true",
                   help="paper-faithful compensator: the paper's features (swa, torque, vx) and model")
    p.add_argument("--out", metavar="FILE.parquet", help="write the run's log here")
    p.add_argument("--force", action="store_true", help="overwrite --out / --video if they exist")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--video", metavar="FILE.mp4", help="render the run to an MP4 after driving")
    _common_run_args(p)

    p = sub.add_parser("analyze", help="the paper's Table I (PCA), Fig 6 (RMSE) and Fig 7 (delay)",
                       description="PCA of the logged features, straight/curve steering RMSE and the delay "
                                   "sweep; writes PNG figures, summary.md and analysis.json.")
    p.add_argument("logs", nargs="+", metavar="LOGS", help="log files or folders of them")
    p.add_argument("--out", default="runs/analyze", metavar="DIR", help="output folder (default runs/analyze)")
    p.add_argument("--json", action="store_true", help="print one JSON object")

    p = sub.add_parser("train", help="train a TDNN (or BP, NARX, LSTM) ensemble to predict e(t+tau)",
                       description="Train an ensemble that predicts the future steering error "
                                   "e(t+tau) = swa_cmd_nominal - swa from tapped delay lines of features.")
    p.add_argument("logs", nargs="+", metavar="LOGS", help="log files or folders of them")
    p.add_argument("--arch", default="tdnn", help="tdnn | bp | narx | lstm (default tdnn)")
    p.add_argument("--ensemble", type=int, default=10, metavar="N", help="members, averaged (default 10)")
    p.add_argument("--horizon", type=float, default=None, metavar="SECONDS",
                   help="prediction horizon tau, a whole number of ticks (default: the delay analyze finds)")
    p.add_argument("--taps", type=int, default=None, metavar="M", help="tapped delay length in ticks")
    p.add_argument("--features", nargs="+", metavar="F",
                   help="feature columns or a preset name ('paper', 'default')")
    p.add_argument("--out", default=None, metavar="DIR", help="model directory (default models/<arch>)")
    p.add_argument("--epochs", type=int, default=None, help="maximum epochs")
    p.add_argument("--force", action="store_true", help="overwrite an existing model directory")
    p.add_argument("--seed", type=int, default=0, help="seed of the first member (default 0)")

    p = sub.add_parser("evaluate", help="score a model (CC, CE, RMSE, fit) or rebuild Table II",
                       description="Score a model on held-out test blocks (or whole unseen logs), or with "
                                   "--table2 rebuild the paper's Table II and Figs 8-9.")
    p.add_argument("items", nargs="+", metavar="MODEL_AND_LOGS", help="MODEL LOGS..., or LOGS... with --table2")
    p.add_argument("--table2", action="store_true", help="rebuild Table II from LOGS")
    p.add_argument("--learning", action="store_true",
                   help="MODEL LOGS: learning curve, prediction on a held-out run, CC/CE against training-set "
                        "size (small ensembles) and the ceiling the actuator's random part sets")
    p.add_argument("--out", default="runs/evaluate", metavar="DIR", help="output folder for tables and figures")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--ensemble", type=int, default=10, metavar="N", help="members for --table2 (default 10)")
    p.add_argument("--epochs", type=int, default=None, help="maximum epochs per --table2 network "
                   "(default 100, LSTM 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first member for --table2 (default 0)")

    p = sub.add_parser("compare", help="no-delay vs delayed vs learned vs known-delay compensator",
                       description="The same scenario and noise seed four ways; writes the four logs, "
                                   "compare.md, compare.json and the paper's Figs 11-12.")
    p.add_argument("--track", default="dlc", help="track (default dlc)")
    p.add_argument("--speed", type=float, metavar="KMH", help="constant target speed instead of the track's")
    p.add_argument("--model", metavar="DIR", help="model directory (default: the committed one)")
    p.add_argument("--out", default="runs/compare", metavar="DIR", help="output folder (default runs/compare)")
    p.add_argument("--video", metavar="FILE.mp4", help="render baseline vs learned side by side")
    p.add_argument("--force", action="store_true", help="overwrite --video if it exists")
    p.add_argument("--json", action="store_true", help="print compare.json to stdout")
    _common_run_args(p)

    p = sub.add_parser("refine", help="closed-loop retraining: drive with the model in the loop, add, retrain",
                       description="Train on a collection, then N times: drive the training roads with the current "
                                   "compensator in the loop, add those logs (target: nominal - measured + the "
                                   "compensation sent one dead time earlier), retrain. Reports held-out scores, the "
                                   "training-road score (which decides when to stop) and the DLC metrics per "
                                   "iteration; OUT/model is the iteration with the best training-road score.")
    p.add_argument("logs", nargs="+", metavar="LOGS", help="a `simcar collect` folder (with held-out test runs)")
    p.add_argument("--iterations", type=int, default=2, metavar="N", help="retraining rounds (default 2)")
    p.add_argument("--runs", type=int, default=6, metavar="R", help="closed-loop runs per training road (default 6)")
    p.add_argument("--tracks", nargs="+", metavar="TRACK", help="training roads (default: the four RFS roads)")
    p.add_argument("--ensemble", type=int, default=10, metavar="N", help="members (default 10)")
    p.add_argument("--epochs", type=int, default=None, help="maximum epochs per training")
    p.add_argument("--workers", type=int, default=1, metavar="K", help="parallel processes for driving (default 1)")
    p.add_argument("--out", default="runs/refine", metavar="DIR", help="output folder (default runs/refine)")
    p.add_argument("--no-early-stop", action="store_true", help="run all N iterations even when the score worsens")
    p.add_argument("--force", action="store_true", help="replace an existing output folder")
    _common_run_args(p)

    p = sub.add_parser("roads", help="the learned compensator on every evaluation road vs the uncompensated run",
                       description="Drive each evaluation track (dlc, iso_lane_change, slalom, crest_road) without "
                                   "and with the learned compensator; report max error and oscillation changes, the "
                                   "do-no-harm bounds (+5 %% / +10 %%) and the model's prediction scores on the "
                                   "uncompensated run. Exit status 1 when a bound is broken.")
    p.add_argument("--model", metavar="DIR", help="model directory (default: the committed one)")
    p.add_argument("--tracks", nargs="+", metavar="TRACK", help="roads (default: every evaluation track)")
    p.add_argument("--out", default="runs/roads", metavar="DIR", help="output folder (default runs/roads)")
    p.add_argument("--workers", type=int, default=1, metavar="K", help="parallel processes (default 1)")
    p.add_argument("--json", action="store_true", help="print one JSON list")
    _common_run_args(p)

    p = sub.add_parser("sweep", help="compare over dead time x speed x seed x track, retraining per dead time",
                       description="For each dead time: collect, train, choose kp by the gain rule on the RFS "
                                   "tracks (simcar/experiments/tuning.py), then compare on dlc and rfs_uturn over speeds and "
                                   "seeds. Writes sweep.json, sweep.md and a heat map.")
    p.add_argument("--workers", type=int, default=2, metavar="K", help="parallel processes (default 2)")
    p.add_argument("--out", default="runs/sweep", metavar="DIR", help="output folder (default runs/sweep)")
    p.add_argument("--dead-times", nargs="+", type=float, metavar="S",
                   default=[0.10, 0.15, 0.20, 0.25, 0.30], help="dead times in seconds")
    p.add_argument("--speeds", nargs="+", type=float, metavar="KMH", default=[20.0, 30.0, 40.0])
    p.add_argument("--seeds", type=int, default=3, metavar="N", help="noise seeds per cell (default 3)")
    p.add_argument("--tracks", nargs="+", default=["dlc", "rfs_uturn"], metavar="TRACK")
    p.add_argument("--config", metavar="FILE.toml", help="TOML overrides")

    p = sub.add_parser("render", help="render logs to a browser-playable MP4 (headless EGL)",
                       description="Rebuild the scene from each log's metadata and replay the logged poses; "
                                   "H.264 MP4 through imageio-ffmpeg.")
    p.add_argument("logs", nargs="+", metavar="LOG")
    p.add_argument("-o", "--output", required=True, metavar="FILE.mp4")
    p.add_argument("--layout", default="side-by-side", help="side-by-side | overlay")
    p.add_argument("--camera", default="chase", help="chase | top | orbit")
    p.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT of each panel, even numbers")
    p.add_argument("--fps", type=int, default=20)
    p.add_argument("--labels", help="comma-separated labels, one per log")
    p.add_argument("--force", action="store_true", help="overwrite the output if it exists")
    p.add_argument("--renderer", default="auto", choices=("auto", "egl", "tiny"),
                   help="auto: EGL (llvmpipe or GPU), else the TinyRenderer with a warning (default auto)")

    p = sub.add_parser("demo", help="the whole paper end to end: collect, analyze, train, compare, render, report",
                       description="Run every stage on built-in defaults into runs/demo/ and write report.md "
                                   "and report.html.")
    p.add_argument("--fast", action="store_true", help="a reduced version in under a minute")
    p.add_argument("--out", default="runs/demo", metavar="DIR")
    p.add_argument("--no-video", action="store_true", help="skip rendering")
    return parser


# sub-command -> (module, function); each function takes the parsed args and returns an exit status
HANDLERS = {
    "collect": ("simcar.experiments.collect", "main"),
    "drive": ("simcar.experiments.drive", "main"),
    "analyze": ("simcar.learn.analysis", "main"),
    "train": ("simcar.learn.nn.train", "main"),
    "evaluate": ("simcar.learn.nn.evaluate", "main"),
    "compare": ("simcar.experiments.compare", "main_compare"),
    "sweep": ("simcar.experiments.sweep", "main"),
    "roads": ("simcar.experiments.roads", "main"),
    "refine": ("simcar.experiments.refine", "main"),
    "render": ("simcar.render.replay", "main"),
    "demo": ("simcar.experiments.demo", "main"),
}
PYBULLET_COMMANDS = ("collect", "drive", "compare", "sweep", "roads", "refine", "render", "demo")


def _import_pybullet_quietly() -> None:
    """Import pybullet with its build-time banner (its C module prints it on stderr) silenced,
    so that an error stays the one line on stderr."""
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            import pybullet  # noqa: F401
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def main(argv: list[str] | None = None) -> int:
    args = _build_parser().parse_args(argv)
    module_name, func_name = HANDLERS[args.command]
    try:
        if args.command in PYBULLET_COMMANDS:
            _import_pybullet_quietly()
        handler = getattr(importlib.import_module(module_name), func_name)
        return int(handler(args) or 0)
    except SimcarError as exc:
        print(f"simcar {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"simcar {args.command}: interrupted; outputs finished before it are kept, the unfinished one "
              "was discarded (no partial file)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
