"""A Gymnasium environment of the delayed-steering problem: `simcar/SteeringDelay-v0`.

Importing this module registers it (`gymnasium.make("simcar/SteeringDelay-v0")`, or
`gymnasium.make("simcar.integrations.gym_env:simcar/SteeringDelay-v0")` without the import).
Needs the 'gym' extra.

One step is one 20 Hz control tick of `simcar.sim.Simulation` (the PyBullet car with the
delayed actuator: by default a 0.15 s dead time and the EPS):

- action (`action="compensation"`, default): the compensation added to the tracker's nominal
  steering-wheel command, rad, Box [-max_compensation_rad, max_compensation_rad]
  (`[compensator]` of the config). `action="command"`: the steering-wheel command itself, rad,
  Box [-max_swa_rad, max_swa_rad]. The sum is clamped to the steering range as in `simulate`.
  With `normalised=True` the action is in [-1, 1], scaled to that range.
- observation: OBSERVED, the learned model's inputs (the `default` feature preset:
  steering_wheel_angle_cmd_nominal rad, vx m/s, yaw_rate_des rad/s, path_curvature_preview 1/m)
  and the path errors and measured angle (lateral_error m, heading_error rad, steering_wheel_angle
  rad), over the last `taps` ticks, oldest first, flattened to (taps * 7,) float32; before `taps`
  ticks have passed the first tick's row fills the window. With `normalised=True` each column is
  standardised by the training collection's mean and standard deviation
  (simcar/data/gym_observation.json, written by tools/gym_observation_stats.py) and clipped to
  +-OBS_CLIP, the bounds of the observation space.
- reward per step: -(|lateral_error| m + steering_rate_weight * |d steering_wheel_angle / dt| rad/s)
  of the tick the action led to; a run that ends off the road, rolled over or stalled gets
  `failure_penalty` more.
- terminated: completed, off_road, rolled_over or stalled; truncated: the config's
  max_duration_s (timeout). `info` holds the tick's log row (less the predictor's columns), the status
  and the nominal command.
- seeds: `reset(seed=s)` runs with noise seed s (actuator disturbance and measurement noise);
  `reset()` with no seed draws one from the environment's generator.
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from simcar.config import ControlParams, RunParams, SimConfig
from simcar.errors import SimcarError
from simcar.learn.nn.data import FEATURE_PRESETS
from simcar.plant.tracks import load_track
from simcar.sim import Simulation

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError:
    raise SimcarError("the Gymnasium environment needs the 'gym' extra: pip install 'simcar[gym]'") from None

ENV_ID = "simcar/SteeringDelay-v0"
FEATURES: tuple[str, ...] = FEATURE_PRESETS["default"]
OBSERVED: tuple[str, ...] = FEATURES + ("lateral_error", "heading_error", "steering_wheel_angle")
"""The columns observed at each of the window's ticks."""
FAILURES = ("off_road", "rolled_over", "stalled")
STATS_FILE = "gym_observation.json"
"""The training collection's statistics of OBSERVED, in the package's data folder."""
OBS_CLIP = 10.0
"""Normalised observations are clipped to this many standard deviations."""
MAX_EPISODE_STEPS = int(RunParams().max_duration_s / ControlParams().control_period_s)
"""Registered with the env: the default config's timeout in ticks (its truncation)."""


NO_PREDICTOR_COLUMNS = ("predicted_error", "predicted_error_spread", "compensation_authority")
"""Log columns that are always NaN here (the agent predicts nothing), left out of `info`."""


def _info_row(row: dict[str, float]) -> dict[str, float]:
    """The tick's log row for `info`, less the predictor's columns (always NaN here)."""
    return {k: v for k, v in row.items() if k not in NO_PREDICTOR_COLUMNS}


class ObservationWindow:
    """The env's observation from log rows: OBSERVED over the last `taps` ticks, oldest first, flattened
    (float32); normalised by the training statistics and clipped to +-OBS_CLIP if asked. A policy trained
    in the env uses it to act as a plug-in compensator in `simcar compare` (examples/train_ppo.py)."""

    def __init__(self, taps: int, normalised: bool) -> None:
        self.taps, self.normalised = taps, normalised
        self._rows: deque[list[float]] = deque(maxlen=taps)
        if normalised:
            mean, std = observation_stats()
            self._mean, self._std = np.tile(mean, taps), np.tile(std, taps)

    def reset(self) -> None:
        self._rows.clear()

    def push(self, row: Mapping[str, float]) -> None:
        values = [row[f] for f in OBSERVED]
        if not self._rows:   # before `taps` ticks the first tick's row fills the window
            self._rows.extend([values] * self.taps)
        else:
            self._rows.append(values)

    def vector(self) -> np.ndarray:
        raw = np.asarray(self._rows, dtype=np.float64).reshape(-1)
        if self.normalised:
            raw = np.clip((raw - self._mean) / self._std, -OBS_CLIP, OBS_CLIP)
        return raw.astype(np.float32)


class SteeringDelayEnv(gym.Env):
    """Path tracking through a delayed steering actuator; see the module docstring."""

    metadata = {"render_modes": []}

    def __init__(self, track: str = "dlc", action: str = "compensation", taps: int = 10,
                 steering_rate_weight: float = 0.05, failure_penalty: float = 100.0,
                 config: SimConfig | None = None, speed_kmh: float | None = None, normalised: bool = False) -> None:
        if action not in ("compensation", "command"):
            raise SimcarError(f"action={action!r}; use 'compensation' or 'command'")
        if not (isinstance(taps, int) and 1 <= taps <= 100):
            raise SimcarError(f"taps={taps!r}; give a whole number of ticks from 1 to 100")
        for name, value in (("steering_rate_weight", steering_rate_weight), ("failure_penalty", failure_penalty)):
            if not (math.isfinite(value) and value >= 0):
                raise SimcarError(f"{name}={value!r} must be finite and >= 0")
        if speed_kmh is not None and not (math.isfinite(speed_kmh) and 0 < speed_kmh <= 150):
            raise SimcarError(f"speed_kmh={speed_kmh!r}; give 1 to 150 km/h or None for the track's profile")
        self.track = load_track(track)
        self.cfg = config or SimConfig()
        self.mode = action
        self.taps = taps
        self.steering_rate_weight = float(steering_rate_weight)
        self.failure_penalty = float(failure_penalty)
        self.speed_override_m_s = None if speed_kmh is None else speed_kmh / 3.6
        limit = self.cfg.compensator.max_compensation_rad if action == "compensation" else self.cfg.vehicle.max_swa_rad
        self.normalised = bool(normalised)
        self._action_scale = float(limit) if self.normalised else 1.0
        n_obs = taps * len(OBSERVED)
        self._window = ObservationWindow(taps, self.normalised)
        if self.normalised:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
            self.observation_space = spaces.Box(-OBS_CLIP, OBS_CLIP, shape=(n_obs,), dtype=np.float32)
        else:
            self.action_space = spaces.Box(-limit, limit, shape=(1,), dtype=np.float32)
            self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float32)
        self._sim: Simulation | None = None
        self._row: dict[str, float] | None = None

    def _obs(self) -> np.ndarray:
        return self._window.vector()

    def _push(self, row: dict[str, float]) -> None:
        self._window.push(row)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        run_seed = int(seed) if seed is not None else int(self.np_random.integers(2 ** 31 - 1))
        self.close()
        self._sim = Simulation(self.track, self.cfg.replace("run", seed=run_seed),
                               speed_override_m_s=self.speed_override_m_s)
        self._window.reset()
        self._row = self._sim.observe()
        self._push(self._row)
        return self._obs(), {"row": _info_row(self._row), "seed": run_seed}

    def step(self, action):
        if self._sim is None or self._row is None:
            raise RuntimeError("call reset() before step()")
        a = self._action_scale * float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0],
                                               self.action_space.low[0], self.action_space.high[0]))
        nominal = self._row["steering_wheel_angle_cmd_nominal"]
        sim = self._sim
        status = sim.act(a if self.mode == "compensation" else a - nominal)
        before = sim.rows[-1]
        if status is None:
            self._row = sim.observe()
            self._push(self._row)
            after = self._row
        else:
            self._row = None
            after = before
        rate = (after["steering_wheel_angle"] - before["steering_wheel_angle"]) / sim.period_s if after is not before \
            else 0.0
        reward = -(abs(after["lateral_error"]) + self.steering_rate_weight * abs(rate))
        if status in FAILURES:
            reward -= self.failure_penalty
        terminated = status is not None and status != "timeout"
        truncated = status == "timeout"
        info = {"row": _info_row(after), "status": status, "nominal_command_rad": nominal}
        return self._obs(), float(reward), terminated, truncated, info

    def close(self) -> None:
        if self._sim is not None:
            self._sim.close()
            self._sim = None


def observation_stats() -> tuple[np.ndarray, np.ndarray]:
    """(mean, std) of OBSERVED over the training collection, from STATS_FILE."""
    import json
    from simcar.resources import data_dir
    path = data_dir() / STATS_FILE
    try:
        cols = json.loads(path.read_text())["columns"]
        return (np.array([cols[c]["mean"] for c in OBSERVED]),
                np.array([max(cols[c]["std"], 1e-9) for c in OBSERVED]))
    except (OSError, KeyError, ValueError):
        raise SimcarError(f"{path} is missing or lacks a column of {', '.join(OBSERVED)}; "
                          "run tools/gym_observation_stats.py on a collection") from None


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="simcar.integrations.gym_env:SteeringDelayEnv",
                 max_episode_steps=MAX_EPISODE_STEPS)
