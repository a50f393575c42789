"""Roll out two policies in `simcar/SteeringDelay-v0` and print their returns.

- zero: no compensation (the delayed baseline);
- learned: the committed TDNN + eq. (5) compensator (`LearnedCompensator`) as the policy,
  fed the tick's log row from `info`.

Run: python examples/gym_rollout.py [SEED]   (needs the 'gym' extra)
"""
from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np

import simcar.integrations.gym_env  # noqa: F401  (registers simcar/SteeringDelay-v0)
from simcar.config import SimConfig
from simcar.control.compensators import LearnedCompensator
from simcar.learn.nn.infer import load_predictor
from simcar.resources import default_model_dir


def rollout(env: gym.Env, policy, seed: int) -> tuple[float, int, str]:
    obs, info = env.reset(seed=seed)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total, steps, done = total + reward, steps + 1, terminated or truncated
    return total, steps, info["status"]


def main() -> None:
    seed = int(sys.argv[1]) if len(sys.argv) > 1 else 0
    env = gym.make("simcar/SteeringDelay-v0")
    learned = LearnedCompensator(load_predictor(default_model_dir()), SimConfig())
    learned.reset()

    def learned_policy(obs, info):
        if info["row"]["t"] == 0.0:
            learned.reset()
        u, _ = learned.compensate(dict(info["row"], predicted_error=float("nan")))
        return np.array([u], dtype=np.float32)

    for name, policy in (("zero", lambda obs, info: np.zeros(1, np.float32)), ("learned", learned_policy)):
        ret, steps, status = rollout(env, policy, seed)
        print(f"{name:8s} return {ret:9.3f} over {steps} steps ({status})")
    env.close()


if __name__ == "__main__":
    main()
