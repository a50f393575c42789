"""The `simcar` command: one sub-command per pipeline stage, nothing else.

Each sub-command's work lives in its own module; this file only declares the
arguments, imports the module lazily (so `simcar --help` is instant) and turns
a SimcarError into one line on stderr with exit status 2.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass

from simcar import __version__
from simcar.config import SENSOR_PRESETS, WORLD_PRESETS, ActuatorParams
from simcar.errors import SimcarError
from simcar.resources import tracks_dir

EPILOG = "Paper: Wang, Shi, Zou, Xin, Chan, 'A Data Driven Method of Feedforward Compensator Optimization " \
         "for Autonomous Vehicle Control'. Each sub-command has its own --help."


EXIT_CODES = ("exit codes: 0 done; 1 a run did not complete (off road, rolled over, stalled, timeout); "
              "2 bad input (one line on stderr); 130 interrupted (Ctrl-C), 143 terminated (SIGTERM): "
              "finished outputs are kept, the unfinished one is discarded")

class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Help that shows each option's default (when it has a real one and the help does not say it)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default in (None, False, argparse.SUPPRESS) or "default" in text or not action.option_strings:
            return text
        default = " ".join(map(str, action.default)) if isinstance(action.default, list) else action.default
        return f"{text} (default {default})".lstrip()


class _Parser(argparse.ArgumentParser):
    """argparse, except that a usage error is one line on stderr (exit 2) like every simcar error."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}; see `{self.prog} --help`\n")


def _add_out_force(p: argparse.ArgumentParser, default: str | None, metavar: str, what: str) -> None:
    """The output convention of every command: --out (default shown) and --force to replace it."""
    p.add_argument("--out", default=default, metavar=metavar, help=what)
    p.add_argument("--force", action="store_true", help="replace outputs that already exist (refused otherwise)")


def _add_actuator_args(p: argparse.ArgumentParser) -> None:
    """--dead-time, --lag, --rate-limit: override [actuator] of the config (see run_options.ACTUATOR_FLAGS);
    the defaults shown are ActuatorParams' own, so the help cannot drift from the config."""
    a = ActuatorParams()
    p.add_argument("--dead-time", type=float, metavar="S",
                   help=f"actuator dead time in seconds, 0 to 1 (default: [actuator] dead_time_s, {a.dead_time_s:g})")
    p.add_argument("--lag", type=float, metavar="S",
                   help=f"actuator first-order lag time constant in seconds, 0 to 1 (default: [actuator] lag_tau_s, "
                        f"{a.lag_tau_s:g}; the \"eps\" model ignores it)")
    p.add_argument("--rate-limit", type=float, metavar="RAD_S",
                   help="steering-wheel rate limit in rad/s, above 0 up to 100 "
                        f"(default: [actuator] rate_limit_rad_s, {a.rate_limit_rad_s:g})")


def _add_strict(p: argparse.ArgumentParser) -> None:
    p.add_argument("--strict", action="store_true",
                   help="refuse a model trained on another actuator or tracker (default: warn in one line)")


def _finish(sub: argparse._SubParsersAction) -> None:
    """Every sub-command's --help: defaults shown, its example and the exit codes at the end."""
    for name, p in sub.choices.items():
        p.formatter_class = _Formatter
        p.epilog = f"example:\n  {COMMANDS[name].example}\n\n{EXIT_CODES}"


def _config_arg(p: argparse.ArgumentParser) -> None:
    """The one --config of every command that runs the car."""
    p.add_argument("--config", metavar="FILE.toml", help="TOML file overriding default parameters "
                   "(tables [vehicle] [actuator] [control] [mpc] [compensator] [run] [sensors] [world]; `simcar config "
                   "--show` prints them all)")
    p.add_argument("--sensors", choices=SENSOR_PRESETS, default=None,
                   help="what the controllers see: 'rtk_ins' (the default: RTK GNSS/INS, MEMS IMU, through the state "
                        "estimator), 'gnss_mems' (a cheaper set), or 'ideal' (the plant's exact state: the oracle); "
                        "overrides [sensors] preset")


def _common_run_args(p: argparse.ArgumentParser) -> None:
    _config_arg(p)
    p.add_argument("--seed", type=int, default=0, help="seed of every random stream (default 0)")


_TERMINATED = []


def _on_sigterm(signum, frame) -> None:
    """SIGTERM unwinds like Ctrl-C (temporary outputs are discarded); main() then exits 143."""
    _TERMINATED.append(signum)
    raise KeyboardInterrupt


def _plugin_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--compensator", metavar="MODULE:CLASS",
                   help="your own compensator, module:Class or path/to/file.py:Class "
                        "(interface: simcar/integrations/plugins.py)")
    p.add_argument("--tracker", metavar="MODULE:CLASS",
                   help="your own path tracker (planning layer), module:Class or path/to/file.py:Class "
                        "(interface: simcar/integrations/plugins.py)")


def _gui_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gui", action="store_true", help="watch it live in PyBullet's window (needs a display; "
                   "headless: xvfb-run -a simcar ...)")
    p.add_argument("--realtime", type=float, default=1.0, metavar="FACTOR",
                   help="with --gui: simulated seconds per wall-clock second (default 1)")
    p.add_argument("--screenshot", metavar="FILE.png", help="with --gui: save what the window shows (trail and "
                   "texts included) when each run ends")
    p.add_argument("--screenshot-every", type=float, metavar="S", help="with --screenshot: also every S "
                   "simulated seconds (FILE_<t>s.png)")


def _collect_parser(sub) -> None:
    """`simcar collect`: its sub-parser and arguments."""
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
    _add_out_force(p, "data/collect", "DIR", "output folder")
    p.add_argument("--workers", type=int, default=1, metavar="K", help="parallel processes (default 1)")
    p.add_argument("--no-delay", action="store_true", help="collect with the ideal actuator")
    p.add_argument("--resume", action="store_true", help="keep complete runs already in DIR and do the rest")
    p.add_argument("--world", choices=WORLD_PRESETS, default=None,
                   help="drive each run on its own car drawn from this [world] preset (everyday, adverse): "
                        "training runs plants 2000+, held-out test runs plants 3000+ (default: the config's car)")
    _add_actuator_args(p)
    _common_run_args(p)


def _identify_parser(sub) -> None:
    """`simcar identify`: its sub-parser and arguments."""
    p = sub.add_parser("identify", help="fit the steering actuator (dead time, lag, gain) from logs",
                       description="Fit the steering actuator from command to measured steering-wheel angle as a "
                                   "dead time (whole ticks and a sub-tick remainder), a first-order lag and a gain, "
                                   "by least squares over a grid of dead times, each scored by its simulation's RMSE; "
                                   "prints the fit beside the pure-delay fit and the [mpc] lines that tell the "
                                   "delay-aware MPC (`[control] tracker = \"mpc\"`) this model. Of a collection "
                                   "folder only the training-split runs are used. Works on imported bags too.")
    p.add_argument("logs", nargs="+", metavar="LOGS", help="log files or folders (.parquet)")
    _add_out_force(p, "actuator.json", "F.json", "where to write the fit")
    p.add_argument("--max-logs", type=int, metavar="N", help="use only the first N logs (sorted by name)")
    p.add_argument("--resamples", type=int, default=0, metavar="N",
                   help="also fit N times on the runs drawn with replacement (a bootstrap over runs) and report "
                        "how much the dead time, lag and gain move (default 0: none; up to 200)")
    p.add_argument("--seed", type=int, default=0, help="the resamples' random seed (default 0)")


def _drive_parser(sub) -> None:
    """`simcar drive`: its sub-parser and arguments."""
    p = sub.add_parser("drive", help="one run on one track; prints tracking metrics",
                       description="Drive one track once and print max/RMS lateral error, steering oscillation, "
                                   "duration and status. --compensate puts the learned feedforward compensator "
                                   "in the loop; with --no-delay as well it measures what the compensator does "
                                   "to an ideal actuator.")
    p.add_argument("--track", required=True, help=f"built-in name ({', '.join(sorted(p.stem for p in tracks_dir().glob('*.toml')))}) "
                   "or a .toml / .csv file")
    p.add_argument("--world", choices=WORLD_PRESETS, default=None,
                   help="the world preset the plant is drawn from ([world] preset; default: the config's, nominal)")
    p.add_argument("--plant", type=int, default=None, metavar="N",
                   help="which draw of the world preset the car is ([world] plant, 0 to 1000000; default 0)")
    p.add_argument("--no-delay", action="store_true", help="ideal actuator: no dead time, lag or noise")
    p.add_argument("--speed", type=float, metavar="KMH", help="constant target speed instead of the track's")
    p.add_argument("--compensate", action="store_true", help="learned feedforward compensator in the loop")
    p.add_argument("--model", metavar="DIR", help="model directory for --compensate (default: the committed one)")
    p.add_argument("--paper", action="store_true",
                   help="paper-faithful compensator: the paper's features (swa, torque, vx) and model")
    _add_out_force(p, None, "FILE.parquet", "write the run's log here (default: no log)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--video", metavar="FILE.mp4", help="render the run to an MP4 after driving")
    p.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT of the --video, even numbers")
    _add_actuator_args(p)
    _add_strict(p)
    p.add_argument("--mcap", metavar="FILE.mcap", help="also write the run as MCAP for Foxglove (extra 'mcap')")
    _plugin_arg(p)
    _gui_args(p)
    _common_run_args(p)


def _analyze_parser(sub) -> None:
    """`simcar analyze`: its sub-parser and arguments."""
    p = sub.add_parser("analyze", help="the paper's Table I (PCA), Fig 6 (RMSE) and Fig 7 (delay)",
                       description="PCA of the logged features, straight/curve steering RMSE and the delay "
                                   "sweep; writes PNG figures, summary.md and analysis.json.")
    p.add_argument("logs", nargs="+", metavar="LOGS", help="log files or folders of them")
    p.add_argument("--out", default="runs/analyze", metavar="DIR", help="output folder (default runs/analyze)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _train_parser(sub) -> None:
    """`simcar train`: its sub-parser and arguments."""
    p = sub.add_parser("train", help="train a TDNN (or BP, NARX, LSTM) ensemble to predict e(t+tau)",
                       description="Train an ensemble that predicts the future steering error "
                                   "e(t+tau) = swa_cmd_nominal - swa from tapped delay lines of features.")
    p.add_argument("logs", nargs="+", metavar="LOGS", help="log files or folders of them")
    p.add_argument("--arch", default="tdnn", help="tdnn | bp | narx | lstm, or the linear models: linear (ridge on "
                   "the TDNN's inputs) | arx (ridge on the NARX's: feature taps and past errors); the linear models are "
                   "fitted in closed form, one member, the ridge penalty chosen on the validation runs (default tdnn)")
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
    p.add_argument("--residual-of", metavar="ACTUATOR.json",
                   help="learn the error of this identified actuator model (simcar identify) instead of the "
                        "steering error: a model for [mpc] actuator_residual_model (default --out "
                        "models/actuator_residual)")


def _evaluate_parser(sub) -> None:
    """`simcar evaluate`: its sub-parser and arguments."""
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
    p.add_argument("--workers", type=int, default=1, metavar="K",
                   help="train --table2's cells and --learning's size curve on K processes, up to 4 per core (the same "
                        "numbers on any K; default 1)")


def _compare_parser(sub) -> None:
    """`simcar compare`: its sub-parser and arguments."""
    p = sub.add_parser("compare", help="no delay vs delayed vs retuned tracker vs compensators vs delay-aware MPC",
                       description="The same scenario every way (no delay; EPS without dead time; delayed baseline; "
                                   "the tracker retuned for the delay, delayed and ideal; delayed + learned "
                                   "compensator, also adapting online and on a linear ARX predictor; delayed + "
                                   "model-based compensator told the dead time, the identified actuator, or that with "
                                   "a learned actuator residual; the delay-aware MPC told the identified actuator, "
                                   "ideal and delayed, with a learned actuator residual, with the learned compensator "
                                   "and that adapting online) over several noise seeds, on one car or on many drawn "
                                   "from a world preset; writes every log, compare.md and compare.json (medians over "
                                   "the seeds with min-max; over plants also p90 and the worst) and the paper's "
                                   "Figs 11-12.")
    p.add_argument("--track", default="dlc", help="track (default dlc)")
    p.add_argument("--speed", type=float, metavar="KMH", help="constant target speed instead of the track's")
    p.add_argument("--model", metavar="DIR", help="model directory (default: the committed one)")
    p.add_argument("--mpc-model", metavar="DIR", help="learned compensator of the MPC + learned run, trained on the "
                   "MPC's own runs (default: the committed models/tdnn_mpc, at the gain rule's stored eq. (5) gains; "
                   "another DIR runs at [compensator]'s gains)")
    p.add_argument("--residual-model", metavar="DIR", help="learned actuator residual of the MPC run that uses one "
                   "(default: the committed models/actuator_residual, at the gain rule's stored gain; another DIR "
                   "runs at [mpc] actuator_residual_gain)")
    _add_out_force(p, "runs/compare", "DIR", "output folder")
    p.add_argument("--video", metavar="FILE.mp4", help="render the baseline, the learned compensator and the MPC side by side (854x480 each)")
    p.add_argument("--json", action="store_true", help="print compare.json to stdout")
    p.add_argument("--mcap", metavar="FILE.mcap", help="also write every run as MCAP for Foxglove (extra 'mcap')")
    _plugin_arg(p)
    _gui_args(p)
    _add_actuator_args(p)
    _add_strict(p)
    _config_arg(p)
    p.add_argument("--seeds", default="0-4", metavar="SEEDS",
                   help="noise seeds, a range 0-4 or a list 0,3,7; figures are medians over them")
    p.add_argument("--workers", type=int, default=1, metavar="K",
                   help="processes that drive the seeds' runs side by side (default 1; the same logs and figures "
                        "whatever K; not with --gui)")
    p.add_argument("--world", choices=WORLD_PRESETS, default=None,
                   help="the cars and roads the plants are drawn from ([world] preset; default: the config's, "
                        "nominal): everyday (payload, tyres +-20 %%, friction 0.7-1.0, wind to 8 m/s) or adverse "
                        "(wet 0.4-0.7, wind 10-15 m/s, worn tyres); the controllers keep the nominal car")
    p.add_argument("--plants", type=int, default=1, metavar="N",
                   help="drive every run on plants 0..N-1 of the world preset (default 1: [world] plant); the "
                        "table gives each run's median / p90 / worst and how often it left the road")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="where the runs go: a local process pool of --workers, or Ray (extra 'ray')")
    p.add_argument("--resume", action="store_true",
                   help="with --plants: continue the comparison in --out, driving only the runs whose logs it "
                        "lacks; the options must be the same (checked against its compare_plan.json) but --runs, "
                        "--plants and --seeds, which may add rows, plants or seeds")
    p.add_argument("--runs", metavar="NAMES", default=None,
                   help="drive only these runs, comma-separated names of compare.json (e.g. baseline,learned,mpc; "
                        "default: every run)")


def _refine_parser(sub) -> None:
    """`simcar refine`: its sub-parser and arguments."""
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
    p.add_argument("--residual-of", metavar="ACTUATOR.json",
                   help="refine the MPC's learned actuator residual instead (LOGS: the MPC's own runs): drive "
                        "`simcar compare`'s MPC row told this identified actuator (simcar identify) with the "
                        "residual in the loop, add those logs, retrain it")
    p.add_argument("--force", action="store_true", help="replace an existing output folder")
    _common_run_args(p)


def _roads_parser(sub) -> None:
    """`simcar roads`: its sub-parser and arguments."""
    p = sub.add_parser("roads", help="the learned compensator on every evaluation road vs the uncompensated run",
                       description="Drive each evaluation track (dlc, iso_lane_change, slalom, crest_road) without "
                                   "and with the learned compensator; report max error and oscillation changes, the "
                                   "do-no-harm bounds (+5 % / +10 %) and the model's prediction scores on the "
                                   "uncompensated run. Exit status 1 when a bound is broken.")
    p.add_argument("--model", metavar="DIR", help="model directory (default: the committed one)")
    p.add_argument("--tracks", nargs="+", metavar="TRACK", help="roads (default: every evaluation track)")
    p.add_argument("--out", default="runs/roads", metavar="DIR", help="output folder (default runs/roads)")
    p.add_argument("--workers", type=int, default=1, metavar="K", help="parallel processes (default 1)")
    p.add_argument("--json", action="store_true", help="print one JSON list")
    _common_run_args(p)


def _sweep_parser(sub) -> None:
    """`simcar sweep`: its sub-parser and arguments."""
    p = sub.add_parser("sweep", help="compare over plant variants x speed x seed x track, retraining per variant",
                       description="For each plant variant (dead time, or any config key a --grid file varies): "
                                   "collect, train, choose kp by the gain rule on the RFS tracks "
                                   "(simcar/experiments/tuning.py), then compare over tracks, speeds and seeds. "
                                   "Prints the plan first; writes cells.jsonl as cells finish (--resume continues), "
                                   "then sweep.json, sweep.md and a heat map.")
    p.add_argument("--grid", metavar="FILE.toml",
                   help="a [sweep] table: section.key = [values] axes, tracks, speeds_kmh, seeds, kp, "
                        "collect_runs_per_track, train_ensemble, train_max_epochs (options below override it)")
    p.add_argument("--backend", default="local", choices=("local", "ray"),
                   help="local: a process pool (default); ray: Ray tasks (pip install 'simcar[ray]')")
    p.add_argument("--address", metavar="ADDR", help="with --backend ray: join this cluster (default: start Ray here)")
    p.add_argument("--workers", type=int, default=2, metavar="K",
                   help="parallel processes; with Ray and no --address, the CPUs of the local instance (default 2)")
    p.add_argument("--cpus-per-task", type=float, default=1.0, metavar="N", help="Ray CPUs per task (default 1)")
    p.add_argument("--resume", action="store_true", help="continue DIR's sweep; finished cells are not rerun")
    p.add_argument("--force", action="store_true", help="start DIR's cells anew (collections and models are kept)")
    p.add_argument("--out", default="runs/sweep", metavar="DIR", help="output folder (default runs/sweep)")
    p.add_argument("--dead-times", nargs="+", type=float, metavar="S",
                   help="dead times in seconds (default 0.1 0.2 0.3)")
    p.add_argument("--speeds", nargs="+", type=float, metavar="KMH", help="speeds (default 20 30 40)")
    p.add_argument("--seeds", type=int, metavar="N", help="noise seeds per cell (default 3)")
    p.add_argument("--tracks", nargs="+", metavar="TRACK", help="evaluation tracks (default dlc iso_lane_change slalom crest_road)")
    p.add_argument("--world", choices=WORLD_PRESETS, default=None,
                   help="drive every cell on --plants drawn cars of this [world] preset (everyday, adverse); the "
                        "collections, models and gains stay on the config's car (default nominal: that car only)")
    p.add_argument("--plants", type=int, default=None, metavar="N",
                   help="with --world: plants 0..N-1 per cell (default 1); the tables' medians run over seeds x plants")
    _config_arg(p)


def _render_parser(sub) -> None:
    """`simcar render`: its sub-parser and arguments."""
    p = sub.add_parser("render", help="render logs to a browser-playable MP4 (headless EGL)",
                       description="Rebuild the scene from each log's metadata and replay the logged poses; "
                                   "H.264 MP4 through imageio-ffmpeg.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="logs written by drive, compare or collect")
    p.add_argument("-o", "--out", "--output", dest="out", required=True, metavar="FILE.mp4",
                   help="the video to write")
    p.add_argument("--force", action="store_true", help="replace outputs that already exist (refused otherwise)")
    p.add_argument("--layout", default="side-by-side", choices=("side-by-side", "overlay"),
                   help="one panel per log, or all cars in one scene")
    p.add_argument("--camera", default="chase", choices=("chase", "top", "orbit"), help="camera rig")
    p.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT of each panel, even numbers")
    p.add_argument("--fps", type=int, default=20, help="frames per second, 1 to 120")
    p.add_argument("--labels", help="comma-separated labels, one per log (default: each log's label)")
    p.add_argument("--track", metavar="FILE", help="the track file the logs were driven on (default: the "
                   "track stored in each log)")
    p.add_argument("--renderer", default="auto", choices=("auto", "egl", "tiny"),
                   help="auto: EGL (llvmpipe or GPU), else the TinyRenderer with a warning (default auto)")


def _export_parser(sub) -> None:
    """`simcar export`: its sub-parser and arguments."""
    p = sub.add_parser("export", help="logs to MCAP for Foxglove: poses, paths, cones, every signal",
                       description="Write logs into one MCAP file: the car's pose as transforms, the driven and "
                                   "reference paths, the cones and every logged signal, each run under its label.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="log files or folders of them")
    p.add_argument("--mcap", required=True, metavar="OUT.mcap")
    p.add_argument("--labels", help="comma-separated labels, one per log (default: each log's run name)")
    p.add_argument("--force", action="store_true", help="overwrite OUT.mcap if it exists")


def _import_parser(sub) -> None:
    """`simcar import`: its sub-parser and arguments."""
    p = sub.add_parser(
        "import", help="Dataspeed drive-by-wire bags (ROS 1, ROS 2, MCAP) to simcar logs on the 20 Hz grid",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Read ROS 1 bags, ROS 2 bag folders and MCAP files (no ROS install needed) and write one "
                    "simcar Parquet log per input, every signal linearly resampled onto the 20 Hz control grid, "
                    "with simcar's column names. Only the steering report is required; columns a real car "
                    "does not record (desired yaw rate without a twist command, path curvature preview, path "
                    "errors, compensation) are left out and listed in the log's metadata. "
                    "Roles: steering (dbw_mkz_msgs/SteeringReport), wheel_speed (dbw_mkz_msgs/WheelSpeedReport), "
                    "imu (sensor_msgs/Imu), twist (geometry_msgs/TwistStamped), twist_cmd (geometry_msgs/Twist), "
                    "pose (geometry_msgs/PoseStamped), gps (sensor_msgs/NavSatFix).",
        epilog="example: simcar import drive.bag ros2_drive/ drive.mcap --out logs/car "
               "--topic imu=/xsens/imu/data && simcar analyze logs/car && "
               "simcar train logs/car --features paper --out models/car")
    p.add_argument("bags", nargs="+", metavar="BAG", help="ROS 1 .bag files, ROS 2 bag folders or .mcap files")
    p.add_argument("--out", default="data/imported", metavar="DIR", help="output folder, one BAG_NAME.parquet per input")
    p.add_argument("--topic", action="append", metavar="ROLE=TOPIC",
                   help="topic of a role instead of Dataspeed's default (/vehicle/steering_report, "
                        "/vehicle/wheel_speed_report, /vehicle/imu/data_raw, /vehicle/twist, /vehicle/cmd_vel, "
                        "/current_pose, /vehicle/gps/fix); repeatable")
    p.add_argument("--nominal", default="cmd", choices=("cmd", "twist", "none"),
                   help="nominal command column: the recorded steering command (a car driven without a "
                        "compensator), rebuilt from the twist command by Dataspeed yaw control, or left out")
    p.add_argument("--max-gap", type=float, default=0.5, metavar="S",
                   help="a topic silent longer than this (or stamps going back) is a clock jump; the longest "
                        "steering stretch is kept")
    p.add_argument("--force", action="store_true", help="replace outputs that exist")
    p.add_argument("--json", action="store_true", help="print one JSON list, one object per bag")


def _export_model_parser(sub) -> None:
    """`simcar export-model`: its sub-parser and arguments."""
    p = sub.add_parser(
        "export-model", help="a trained model as one ONNX graph for a car's control node",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Write the ensemble (tdnn, bp or narx) as one ONNX graph: input `features` (N, taps, F) in "
                    "raw SI units, oldest row first, columns in model.json's order (NARX also `past_errors` "
                    "(N, q) in rad); the standardisation, every member and the ensemble mean are inside the "
                    "graph; output `predicted_error_rad` (N,), e(t + horizon). model.json's features, taps, "
                    "horizon and units are copied into the ONNX metadata. With --check, onnxruntime's outputs "
                    "are compared with the NumPy predictor on LOGS' windows and one-window latency is timed.",
        epilog="example: simcar export-model models/tdnn_paper --onnx tdnn_paper.onnx --check logs/car")
    p.add_argument("model", metavar="MODEL", help="model directory (weights.safetensors + model.json)")
    p.add_argument("--onnx", required=True, metavar="OUT.onnx", help="ONNX file to write")
    p.add_argument("--check", nargs="+", metavar="LOGS", help="logs whose windows check onnxruntime against NumPy")
    p.add_argument("--force", action="store_true", help="overwrite OUT.onnx if it exists")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _demo_parser(sub) -> None:
    """`simcar demo`: its sub-parser and arguments."""
    p = sub.add_parser("demo", help="the whole paper end to end: collect, analyze, train, compare, render, report",
                       description="Run every stage on built-in defaults into runs/demo/ and write report.md "
                                   "and report.html.")
    p.add_argument("--fast", action="store_true", help="every stage, smaller (3 runs per road, 3 members, 3 seeds, 6 runs compared, 480x270 video, no Table II)")
    _add_out_force(p, "runs/demo", "DIR", "output folder (replaced as a whole with --force)")
    p.add_argument("--no-video", action="store_true", help="skip rendering")


def _config_parser(sub) -> None:
    """`simcar config`: its sub-parser and arguments."""
    p = sub.add_parser("config", help="print the effective config as TOML",
                       description="Print every parameter of a run (the defaults of simcar/config.py, overridden "
                                   "by --config) as a TOML file that --config accepts.")
    p.add_argument("--show", action="store_true", help="print the effective config as TOML")
    _config_arg(p)


@dataclass(frozen=True)
class Command:
    """One sub-command: the function that declares its arguments, the `module:function` that runs it
    (imported only when the command runs, so that `simcar --help` loads none of the layers below; it takes
    the parsed args and returns the exit status), whether it loads PyBullet, and the example its --help ends
    with."""
    declare: Callable[[argparse._SubParsersAction], None]
    entry: str
    pybullet: bool
    example: str


COMMANDS = {
    "collect": Command(_collect_parser, "simcar.experiments.collect:main", True,
        "simcar collect --out data/collect --workers 2 --dead-time 0.25"),
    "identify": Command(_identify_parser, "simcar.experiments.identify:main", False,
        "simcar identify data/collect --out runs/actuator.json --force"),
    "drive": Command(_drive_parser, "simcar.experiments.drive:main", True,
        "simcar drive --track dlc --compensate --dead-time 0.3 --speed 40 --json"),
    "analyze": Command(_analyze_parser, "simcar.learn.analysis:main", False,
        "simcar analyze data/collect --out runs/analyze"),
    "train": Command(_train_parser, "simcar.learn.nn.train:main", False,
        "simcar train data/collect --out models/tdnn_0.3 --force"),
    "evaluate": Command(_evaluate_parser, "simcar.learn.nn.evaluate:main", False,
        "simcar evaluate models/tdnn data/collect"),
    "compare": Command(_compare_parser, "simcar.experiments.compare:main_compare", True,
        "simcar compare --track dlc --speed 30 --dead-time 0.2 --out runs/compare --force"),
    "refine": Command(_refine_parser, "simcar.experiments.refine:main", True,
        "simcar refine data/collect --iterations 2 --out runs/refine"),
    "roads": Command(_roads_parser, "simcar.experiments.roads:main", True,
        "simcar roads --out runs/roads --workers 2"),
    "sweep": Command(_sweep_parser, "simcar.experiments.sweep.run:main", True,
        "simcar sweep --dead-times 0.1 0.2 0.3 --speeds 30 --seeds 1 --tracks dlc"),
    "render": Command(_render_parser, "simcar.render.replay:main", True,
        "simcar render runs/compare/baseline.parquet runs/compare/learned.parquet --out cmp.mp4 "
        "--labels baseline,learned --size 960x540"),
    "export": Command(_export_parser, "simcar.integrations.mcap_export:main", True,
        "simcar export runs/compare/baseline.parquet runs/compare/learned.parquet --mcap runs.mcap"),
    "import": Command(_import_parser, "simcar.integrations.bag_import:main", False,
        "simcar import drive.bag ros2_drive/ drive.mcap --out logs/car --topic imu=/xsens/imu/data"),
    "export-model": Command(_export_model_parser, "simcar.learn.nn.onnx_export:main", False,
        "simcar export-model models/tdnn_paper --onnx tdnn_paper.onnx --check logs/car"),
    "demo": Command(_demo_parser, "simcar.experiments.demo:main", True,
        "simcar demo --fast --out runs/demo"),
    "config": Command(_config_parser, "simcar.experiments.run_options:main_config", False,
        "simcar config --show --config my.toml > effective.toml"),
}
"""Every sub-command, in the order `simcar --help` lists them."""


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="simcar", epilog=f"{EPILOG}\n\n{EXIT_CODES}", formatter_class=_Formatter,
        description="Delayed steering, path tracking and a learned feedforward compensator on a simulated "
                    "Lincoln MKZ (PyBullet).")
    parser.add_argument("--version", action="version", version=f"simcar {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS.values():
        command.declare(sub)
    _finish(sub)
    parser.commands = sub.choices
    return parser


def handler(command: str) -> Callable[[argparse.Namespace], int]:
    """The function that runs `command` (COMMANDS' entry), imported now."""
    module, function = COMMANDS[command].entry.split(":")
    return getattr(importlib.import_module(module), function)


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
    parser = _build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:   # name the sub-command's own --help, not simcar's
        parser.commands[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        if COMMANDS[args.command].pybullet:
            _import_pybullet_quietly()
        status = int(handler(args.command)(args) or 0)
        return 143 if _TERMINATED and status == 130 else status
    except SimcarError as exc:
        print(f"simcar {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"simcar {args.command}: {'terminated' if _TERMINATED else 'interrupted'}; outputs finished "
              "before it are kept, the unfinished one was discarded (no partial file)", file=sys.stderr)
        return 143 if _TERMINATED else 130


if __name__ == "__main__":
    sys.exit(main())
