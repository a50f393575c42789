"""Per-tick cost of the delay-aware MPC tracker (`[control] tracker = "mpc"`) on the DLC: the time of
its `command(obs)` (rollout through the pipeline, discretisation, the dense QP) measured inside a real
run, one core. Target: <= 2 ms per tick. `python bench/mpc_bench.py` prints it as JSON."""
from __future__ import annotations

import json
import time

import numpy as np


def measure_mpc() -> dict:
    from simcar.config import SimConfig
    from simcar.plant.tracks import load_track
    from simcar.sim import default_tracker, simulate

    times: list[float] = []

    def timed(track, cfg, speed_override_m_s, speed_scale):
        inner = default_tracker(track, cfg, speed_override_m_s, speed_scale)

        class Timed:
            name, faults, columns = inner.name, inner.faults, inner.columns

            def fault_summary(self):
                return inner.fault_summary()

            def command(self, obs):
                t0 = time.perf_counter_ns()
                out = inner.command(obs)
                times.append((time.perf_counter_ns() - t0) / 1e3)
                return out
        return Timed()
    cfg = SimConfig().replace("control", tracker="mpc")
    run = simulate(load_track("dlc"), cfg, tracker_factory=timed)
    us = np.array(times)
    return {"ticks": len(us), "status": run.status, "median_us": round(float(np.median(us)), 1),
            "p99_us": round(float(np.percentile(us, 99)), 1), "horizon_ticks": cfg.mpc.horizon_ticks}


if __name__ == "__main__":
    print(json.dumps(measure_mpc(), indent=1))
