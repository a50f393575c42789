"""The Gymnasium environment: check_env, seeds, the zero policy matches `simulate`, the command mode."""
import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="the Gymnasium environment needs the 'gym' extra")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import simcar.integrations.gym_env  # noqa: E402,F401  (registers the environment)
from simcar.config import SimConfig  # noqa: E402
from simcar.errors import SimcarError  # noqa: E402
from simcar.plant.tracks import load_track  # noqa: E402
from simcar.sim import simulate  # noqa: E402


def _rollout(env, policy, seed):
    obs, info = env.reset(seed=seed)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += reward
        steps += 1
        done = terminated or truncated
    return total, steps, info


def test_check_env_passes():
    env = gym.make("simcar/SteeringDelay-v0").unwrapped
    check_env(env, skip_render_check=True)
    env.close()


def test_zero_compensation_is_the_simulated_baseline_and_seeds_are_honoured():
    env = gym.make("simcar/SteeringDelay-v0")
    zero = np.zeros(1, np.float32)
    ret, steps, info = _rollout(env, lambda o, i: zero, 3)
    assert info["status"] == "completed"
    sim = env.unwrapped._sim
    assert sim is None or sim.status == "completed"
    base = simulate(load_track("dlc"), SimConfig().replace("run", seed=3))
    assert steps == len(base.columns["t"])
    lat, swa = base.columns["lateral_error"], base.columns["steering_wheel_angle"]
    rate = np.abs(np.diff(swa)) / 0.05
    expected = -(np.abs(lat[1:]).sum() + abs(lat[-1]) + 0.05 * rate.sum())
    assert ret == pytest.approx(expected, rel=1e-9)
    again, _, _ = _rollout(env, lambda o, i: zero, 3)
    other, _, _ = _rollout(env, lambda o, i: zero, 4)
    assert again == ret and other != ret
    env.close()


def test_command_mode_with_the_nominal_command_matches_zero_compensation_and_failure_is_penalised():
    cmd_env = gym.make("simcar/SteeringDelay-v0", action="command")
    comp_env = gym.make("simcar/SteeringDelay-v0")
    nominal = lambda o, i: np.array([i["row"]["steering_wheel_angle_cmd_nominal"]], np.float32)  # noqa: E731
    # float32 actions: the command mode's nominal is rounded, so compare loosely
    r_cmd, _, _ = _rollout(cmd_env, nominal, 0)
    r_zero, _, _ = _rollout(comp_env, lambda o, i: np.zeros(1, np.float32), 0)
    assert r_cmd == pytest.approx(r_zero, rel=0.05)
    full_lock = lambda o, i: cmd_env.action_space.high  # noqa: E731
    r_bad, steps, info = _rollout(cmd_env, full_lock, 0)
    assert info["status"] in ("off_road", "rolled_over") and r_bad < -100 and steps < 200
    for env in (cmd_env, comp_env):
        env.close()


def test_bad_options_are_refused():
    for kwargs in ({"action": "throttle"}, {"taps": 0}, {"steering_rate_weight": -1.0}, {"speed_kmh": 500.0}):
        with pytest.raises(SimcarError):
            simcar.integrations.gym_env.SteeringDelayEnv(**kwargs)


def test_example_rollout_prints_both_returns_and_the_learned_one_is_better():
    import os
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, str(root / "examples" / "gym_rollout.py")], capture_output=True, text=True,
                         timeout=120, cwd=root, env=dict(os.environ, PYTHONPATH=str(root))).stdout
    returns = {line.split()[0]: float(line.split()[2]) for line in out.splitlines() if " return " in line}
    assert set(returns) == {"zero", "learned"} and returns["learned"] > returns["zero"]


def test_the_normalised_env_scales_actions_and_bounds_observations_by_the_training_statistics():
    env = gym.make("simcar/SteeringDelay-v0", normalised=True)
    assert env.spec.max_episode_steps == simcar.integrations.gym_env.MAX_EPISODE_STEPS > 1000
    raw = env.unwrapped
    check_env(raw, skip_render_check=True)
    assert (raw.action_space.low[0], raw.action_space.high[0]) == (-1.0, 1.0)
    assert np.all(np.isfinite(raw.observation_space.high)) and raw.observation_space.shape == (70,)
    obs, info = env.reset(seed=0)
    assert np.all(np.abs(obs) <= raw.observation_space.high)
    mean, std = simcar.integrations.gym_env.observation_stats()
    row = info["row"]
    last = obs[-len(mean):]   # the newest tick: (value - mean) / std of each observed column
    expected = [(row[c] - m) / s for c, m, s in zip(simcar.integrations.gym_env.OBSERVED, mean, std)]
    np.testing.assert_allclose(last, np.clip(expected, -10, 10), rtol=1e-5, atol=1e-5)
    seen = []
    for _ in range(30):
        obs, _, _, _, info = env.step(np.ones(1, np.float32))
        seen.append(raw._sim.rows[-1]["compensation"])   # the row the action was sent on
    limit = SimConfig().compensator.max_compensation_rad
    assert max(seen) == pytest.approx(limit, rel=1e-6)   # action 1 is the full compensation
    assert np.all(np.abs(obs) <= 10.0)
    env.close()
