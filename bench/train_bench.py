"""Training benchmark: a 10-member TDNN ensemble on about 6000 samples, vectorised
versus a Python loop over members (same seeds, same epochs, same run).

`measure_training()` returns a dict; `python bench/train_bench.py` prints it as JSON.
Uses data/collect when it exists, synthetic logs of the same size otherwise.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

COLLECT_DIR = Path("data/collect")


def _logs(n_rows_total: int):
    from simcar.learn.training_logs import load_logs
    from simcar.learn.nn.data import ERROR_COLUMNS, FEATURE_PRESETS
    from simcar.learn.nn.synthetic import synth_logs
    if (COLLECT_DIR / "manifest.json").exists():
        return load_logs([COLLECT_DIR], FEATURE_PRESETS["default"] + ERROR_COLUMNS + ("steering_wheel_angle_cmd",)), \
            str(COLLECT_DIR)
    return synth_logs(n_logs=6, n_rows=n_rows_total // 6), "synthetic"


def measure_training(n_rows_total: int = 6000, members: int = 10, loop_epochs: int = 15, seed: int = 0,
                     repeats: int = 3) -> dict:
    """Seconds for the default `simcar train` ensemble, and vectorised vs loop at fixed epochs (best of `repeats`)."""
    import torch
    from simcar.learn.nn.data import FEATURE_PRESETS, Normalisation, split_windows
    from simcar.learn.nn.spec import NetSpec
    from simcar.learn.nn.train import TORCH_THREADS, FitSettings, fit_ensemble, fit_members_one_by_one, train_model
    torch.set_num_threads(TORCH_THREADS)
    logs, source = _logs(n_rows_total)
    t0 = time.perf_counter()
    art = train_model(logs, "tdnn", ensemble=members, seed=seed)
    default_total_s = time.perf_counter() - t0
    feats = FEATURE_PRESETS["default"]
    spec = NetSpec.make("tdnn", len(feats))
    blocks = split_windows(logs, feats, spec.taps, 0, art.horizon_ticks)
    norm = Normalisation.fit(blocks["train"])
    settings = FitSettings(loop_epochs, None)
    seeds = [seed + i for i in range(members)]
    vectorised, loop = [], []
    for _ in range(repeats):   # alternate and keep the fastest of each: robust to other load on the machine
        t0 = time.perf_counter()
        fit_ensemble(spec, norm, blocks["train"], blocks["val"], seeds, settings)
        vectorised.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        fit_members_one_by_one(spec, norm, blocks["train"], blocks["val"], seeds, settings)
        loop.append(time.perf_counter() - t0)
    vectorised_s, loop_s = min(vectorised), min(loop)
    return {"data": source, "rows": int(sum(len(lg) for lg in logs)), "n_train": art.training["n_train"],
            "members": members, "torch_threads": torch.get_num_threads(),
            "default_train_s": round(default_total_s, 3),
            "default_epochs_run": art.training["epochs_run"], "batch_size": art.training["batch_size"],
            "lr": art.training["lr"],
            "samples_epochs_per_s": round(art.training["n_train"] * art.training["epochs_run"] / default_total_s),
            "heldout_cc": round(art.metrics["test"]["all"]["cc"], 4), "heldout_ce": round(art.metrics["test"]["all"]["ce"], 4),
            "fixed_epochs": loop_epochs, "repeats": repeats, "vectorised_s": round(vectorised_s, 3), "loop_s": round(loop_s, 3),
            "speedup": round(loop_s / vectorised_s, 2)}


if __name__ == "__main__":
    print(json.dumps(measure_training(), indent=1))
