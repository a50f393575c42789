"""Per-tick latency of the online predictor: NumPy `OnlinePredictor.step` (with the members' spread,
and without it) versus a torch forward pass of the same ensemble on the same window (one thread).
Target: <= 10 us per step with the spread for the 10-member TDNN (one core).

`measure_latency()` returns a dict; `python bench/predictor_bench.py` prints it as JSON.
Uses models/tdnn when it exists, otherwise a 10-member TDNN trained briefly on synthetic logs.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from simcar.resources import default_model_dir

DEFAULT_MODEL = default_model_dir()


def _artifact(model_dir: Path):
    from simcar.learn.nn.artifact import load_artifact
    from simcar.learn.nn.synthetic import synth_logs
    from simcar.learn.nn.train import train_model
    if (model_dir / "model.json").exists():
        return load_artifact(model_dir), str(model_dir)
    return train_model(synth_logs(2, 600), "tdnn", ensemble=10, max_epochs=2), "synthetic tdnn x10"


def measure_latency(model_dir: str | Path = DEFAULT_MODEL, n_steps: int = 5000) -> dict:
    """Median and 99th-percentile microseconds per tick, NumPy and torch."""
    import torch
    from simcar.learn.nn.infer import OnlinePredictor
    from simcar.learn.nn.nets import forward, prepare
    from simcar.learn.nn.synthetic import synth_columns
    torch.set_num_threads(1)
    art, source = _artifact(Path(model_dir))
    cols = synth_columns(n_steps, seed=3)
    rows = [{name: float(cols[name][k]) for name in cols} for k in range(n_steps)]
    def step_us(pred) -> np.ndarray:
        out = np.empty(n_steps)
        for k, row in enumerate(rows):
            t0 = time.perf_counter_ns()
            pred.step(row)
            out[k] = (time.perf_counter_ns() - t0) / 1e3
        return out
    numpy_us = step_us(OnlinePredictor(art))
    no_spread_us = step_us(OnlinePredictor(art, spread=False))
    params = {k: torch.as_tensor(v) for k, v in art.params.items()}
    norm, spec = art.normalisation, art.spec
    data = np.stack([cols[f] for f in art.features], axis=1)
    err = cols["steering_wheel_angle_cmd_nominal"] - cols["steering_wheel_angle"]
    torch_us = []
    with torch.no_grad():
        for k in range(spec.span - 1, n_steps):
            t0 = time.perf_counter_ns()
            x = torch.as_tensor((data[k - spec.taps + 1:k + 1] - norm.feature_mean) / norm.feature_std)[None]
            e = torch.as_tensor((err[k - spec.error_taps + 1:k + 1] - norm.target_mean) / norm.target_std)[None] \
                if spec.error_taps else torch.zeros(1, 0, dtype=torch.float64)
            float(forward(spec, params, prepare(spec, x, e)).mean()) * norm.target_std + norm.target_mean
            torch_us.append((time.perf_counter_ns() - t0) / 1e3)
    steady = numpy_us[spec.span:]
    return {"model": source, "arch": spec.arch, "members": art.ensemble_size, "steps": n_steps,
            "numpy_median_us": round(float(np.median(steady)), 2),
            "numpy_p99_us": round(float(np.percentile(steady, 99)), 2),
            "numpy_no_spread_median_us": round(float(np.median(no_spread_us[spec.span:])), 2),
            "torch_median_us": round(float(np.median(torch_us)), 2),
            "torch_p99_us": round(float(np.percentile(torch_us, 99)), 2)}


if __name__ == "__main__":
    print(json.dumps(measure_latency(), indent=1))
