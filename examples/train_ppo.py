"""Train Stable-Baselines3's PPO as a steering compensator in `simcar/SteeringDelay-v0`, then drive it in
`simcar compare` as a plug-in compensator beside the learned one.

Training: the normalised env (actions in [-1, 1], observations standardised by the training
collection's statistics) on the four RFS training roads, one env per road (the roads the learned
compensator is trained on; no evaluation road), noise seeds drawn from 10 000 up. Every
`--eval-every` steps the deterministic policy drives the DLC (an evaluation road) at seeds 0-2 and
its mean return is logged beside the zero policy's (no compensation): the learning curve.

Writes OUT/policy.zip, OUT/learning_curve.json and OUT/learning_curve.png (default OUT runs/ppo).
Needs the 'gym' extra and stable-baselines3 (`pip install stable-baselines3`).

    python examples/train_ppo.py [--steps 100000] [--out runs/ppo] [--seed 0]
    simcar compare --track dlc --seeds 0-4 --compensator examples/train_ppo.py:PpoCompensator

`PpoCompensator` loads OUT/policy.zip (`SIMCAR_PPO_POLICY` names another file).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

TRAINING_ROADS = ("rfs_straight", "rfs_uturn", "rfs_slope", "rfs_esses")
EVAL_TRACK, EVAL_SEEDS = "dlc", (0, 1, 2)
DEFAULT_POLICY = Path("runs/ppo/policy.zip")


class PpoCompensator:
    """The trained PPO policy as a plug-in compensator (the interface of simcar/integrations/plugins.py):
    the env's own observation window over the tick's log rows, the action scaled to the compensation."""

    name = "ppo"

    def __init__(self, cfg) -> None:
        from stable_baselines3 import PPO
        from simcar.integrations.gym_env import ObservationWindow
        path = Path(os.environ.get("SIMCAR_PPO_POLICY", DEFAULT_POLICY))
        if not path.is_file():
            raise FileNotFoundError(f"{path}: train a policy first with python examples/train_ppo.py")
        self.policy = PPO.load(path, device="cpu")
        self.window = ObservationWindow(10, normalised=True)
        self.limit_rad = cfg.compensator.max_compensation_rad

    def reset(self) -> None:
        self.window.reset()

    def compensate(self, row: dict[str, float]) -> tuple[float, float]:
        self.window.push(row)
        action, _ = self.policy.predict(self.window.vector(), deterministic=True)
        return float(np.clip(action[0], -1.0, 1.0)) * self.limit_rad, math.nan


def episode_return(env, act, seed: int) -> float:
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(act(obs))
        total += reward
        done = terminated or truncated
    return total


def main() -> None:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    import simcar.integrations.gym_env  # noqa: F401  (registers the env)

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=100_000, help="environment steps to train (default 100000)")
    parser.add_argument("--eval-every", type=int, default=10_000, help="steps between learning-curve points")
    parser.add_argument("--out", type=Path, default=DEFAULT_POLICY.parent)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if not 1_000 <= args.steps <= 10_000_000 or not 1_000 <= args.eval_every <= args.steps:
        sys.exit("train_ppo: --steps must be 1000 to 10^7 and --eval-every 1000 to --steps")
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    roads = iter(TRAINING_ROADS * 1000)
    venv = make_vec_env(lambda: gym.make("simcar/SteeringDelay-v0", track=next(roads), normalised=True),
                        n_envs=len(TRAINING_ROADS), seed=10_000 + args.seed)
    evaluation = gym.make("simcar/SteeringDelay-v0", track=EVAL_TRACK, normalised=True)
    zero = float(np.mean([episode_return(evaluation, lambda o: np.zeros(1, np.float32), s) for s in EVAL_SEEDS]))
    curve = []
    t0 = time.perf_counter()

    class Curve(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % args.eval_every < venv.num_envs:
                act = lambda o: self.model.predict(o, deterministic=True)[0]  # noqa: E731
                ret = float(np.mean([episode_return(evaluation, act, s) for s in EVAL_SEEDS]))
                curve.append({"steps": self.num_timesteps, "return": ret, "wall_s": time.perf_counter() - t0})
                print(f"{self.num_timesteps:7d} steps: DLC return {ret:8.2f} (zero policy {zero:.2f})", flush=True)
            return True

    model = PPO("MlpPolicy", venv, seed=args.seed, device="cpu", n_steps=512, batch_size=256, learning_rate=3e-4,
                gamma=0.98, policy_kwargs={"log_std_init": -2.0, "net_arch": [64, 64]}, verbose=0)
    model.learn(total_timesteps=args.steps, callback=Curve())
    model.save(args.out / "policy.zip")
    best = max(curve, key=lambda c: c["return"]) if curve else None
    result = {"zero_policy_return": zero, "eval_track": EVAL_TRACK, "eval_seeds": list(EVAL_SEEDS),
              "training_roads": list(TRAINING_ROADS), "steps": args.steps, "curve": curve,
              "final_return": curve[-1]["return"] if curve else None,
              "final_gain_percent": 100 * (curve[-1]["return"] - zero) / abs(zero) if curve else None,
              "best": best, "seconds": round(time.perf_counter() - t0, 1)}
    (args.out / "learning_curve.json").write_text(json.dumps(result, indent=1) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
    ax.plot([c["steps"] for c in curve], [c["return"] for c in curve], "o-", label="PPO (deterministic)")
    ax.axhline(zero, color="tab:red", ls="--", label="zero policy (no compensation)")
    ax.set(xlabel="environment steps", ylabel=f"return on {EVAL_TRACK} (mean of seeds 0-2)",
           title="PPO compensator, trained on the RFS roads")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(args.out / "learning_curve.png", dpi=120)
    print(f"final return {result['final_return']:.2f} against {zero:.2f} for the zero policy "
          f"({result['final_gain_percent']:+.1f} %); wrote {args.out}/policy.zip, learning_curve.json/.png")


if __name__ == "__main__":
    main()
