"""Sections 3-6: training, predictor and rendering (their measuring code in train_bench.py,
predictor_bench.py, render_bench.py), and the demo's stage timings."""
from __future__ import annotations

import datetime as _dt
import json
import tempfile
from pathlib import Path
from typing import Any

from common import DEMO_TIMINGS, REPS, ROOT, _optional, median_dicts


def bench_training(quick: bool) -> dict[str, Any]:
    mod, why = _optional("train_bench")
    if mod is None:
        return {"skipped": why}
    reps = REPS["training"][quick]
    samples = [mod.measure_training() for _ in range(reps)]
    out = median_dicts(samples)
    if "vectorised_s" in out and "loop_s" in out and out["vectorised_s"]:
        out["loop_over_vectorised"] = round(out["loop_s"] / out["vectorised_s"], 2)
    out["repetitions"] = reps
    return out


def bench_predictor(quick: bool) -> dict[str, Any]:
    mod, why = _optional("predictor_bench")
    if mod is None:
        return {"skipped": why}
    reps = REPS["predictor"][quick]
    samples = [mod.measure_latency() for _ in range(reps)]
    out = median_dicts(samples)
    if out.get("numpy_median_us"):
        out["torch_over_numpy"] = round(out["torch_median_us"] / out["numpy_median_us"], 2)
    out["repetitions"] = reps
    return out


def bench_rendering(quick: bool) -> dict[str, Any]:
    mod, why = _optional("render_bench")
    if mod is None:
        return {"skipped": why}
    reps = REPS["rendering"][quick]
    if quick and all(hasattr(mod, n) for n in ("_dlc_logs", "_head", "renderer_fps")):
        # frames per second only; the full 24 s two-panel comparison video is left to the full bench
        from simcar.render.replay_scene import egl_status
        with tempfile.TemporaryDirectory(prefix="simcar-bench-render-") as tmp:
            folder = Path(tmp)
            baseline, _ = mod._dlc_logs(folder)
            short = mod._head(baseline, 3.0, folder / "short.parquet")
            egl_ok, egl_why = egl_status()
            samples = [{"egl": egl_ok or egl_why,
                        "egl_fps_1280x720": mod.renderer_fps("egl", short, folder / "egl.mp4") if egl_ok else None,
                        "tiny_fps_1280x720": mod.renderer_fps("tiny", short, folder / "tiny.mp4")}
                       for _ in range(reps)]
        out = median_dicts(samples)
        out["dlc_compare"] = "skipped in --quick (run bench/run.py without --quick)"
    else:
        run = getattr(mod, "run", None) or getattr(mod, "measure_rendering", None)
        if run is None:
            return {"skipped": "bench/render_bench.py has no run() function"}
        out = median_dicts([run() for _ in range(reps)])
    egl, tiny = out.get("egl_fps_1280x720"), out.get("tiny_fps_1280x720")
    if isinstance(egl, (int, float)) and isinstance(tiny, (int, float)) and tiny:
        out["egl_over_tiny"] = round(egl / tiny, 2)
    out["repetitions"] = reps
    return out


# ------------------------------------------------------------------ 6. demo

def bench_demo(quick: bool) -> dict[str, Any]:
    if not DEMO_TIMINGS.exists():
        return {"skipped": f"{DEMO_TIMINGS.relative_to(ROOT)} is missing; run `make demo` first"}
    data = json.loads(DEMO_TIMINGS.read_text())
    stages = data.get("stages_s", data)
    return {"source": str(DEMO_TIMINGS.relative_to(ROOT)), "fast": data.get("fast"),
            "stages_s": stages, "total_s": data.get("total_s", round(sum(stages.values()), 1)),
            "timings_mtime": _dt.datetime.fromtimestamp(DEMO_TIMINGS.stat().st_mtime, _dt.timezone.utc)
            .isoformat(timespec="seconds")}
