"""The plant's figures do not depend on its time step: the default rate against a 4x finer one, and the
control period honoured exactly at both (docs/convergence.md has the full study)."""
import dataclasses

import numpy as np
import pytest

from simcar.config import SimConfig
from simcar.plant.pybullet_plant import PyBulletPlant
from simcar.plant.steering_actuator import make_actuator
from simcar.plant.tracks import load_track
from simcar.sim import simulate

DEFAULT = SimConfig().replace("sensors", preset="ideal")
"""The plant's own convergence: exact sensors (noise would be the same per tick, but the estimator's
linearisation would amplify the plant's differences into its own)."""
FINER = DEFAULT.replace("control", physics_hz=4 * DEFAULT.control.physics_hz)
"""The same plant with a 4x shorter physics step (the Bullet substeps per step kept)."""
TOLERANCE = 0.015
"""Relative agreement asked of the max lateral error (the study finds under 0.6 % on the DLC's full run)."""


def _first_lane_change(cfg: SimConfig):
    cfg = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, max_duration_s=10.0, seed=1))
    return simulate(load_track("dlc"), cfg)


def test_the_default_step_and_a_4x_finer_one_give_the_same_dlc_figures():
    coarse, fine = _first_lane_change(DEFAULT), _first_lane_change(FINER)
    for key in ("max_abs_lateral_error", "steering_oscillation"):
        assert coarse.metrics[key] == pytest.approx(fine.metrics[key], rel=TOLERANCE), key
    # the log keeps its 20 Hz ticks at either rate
    period = DEFAULT.control.control_period_s
    for run in (coarse, fine):
        t = run.columns["t"]
        assert np.array_equal(t, np.arange(len(t)) * period)


def _eps_step_response(cfg: SimConfig, ticks: int = 12) -> np.ndarray:
    """The EPS column angle (rad) at each tick's end for a 1 rad step commanded at tick 2, car parked."""
    actuator = make_actuator(cfg.actuator, cfg.control.control_period_s, np.random.default_rng(0))
    angles = []
    with PyBulletPlant(load_track("rfs_straight"), cfg, 0.0) as plant:
        for k in range(ticks):
            reference, _ = actuator.step(1.0 if k >= 2 else 0.0)
            plant.apply_steering(reference, cfg.control.control_period_s)
            plant.step()
            angles.append(plant.eps.angle_rad)
    return np.array(angles)


def test_the_dead_time_ends_on_the_same_tick_at_either_rate():
    quiet = DEFAULT.replace("actuator", eps_disturbance_std_rad=0.0, measurement_noise_std_rad=0.0)
    ticks = round(quiet.actuator.dead_time_s / quiet.control.control_period_s)
    coarse = _eps_step_response(quiet)
    fine = _eps_step_response(quiet.replace("control", physics_hz=4 * quiet.control.physics_hz))
    for angles in (coarse, fine):
        # commanded at tick 2, the column starts moving in the period that begins a dead time later
        assert np.all(angles[:2 + ticks] == 0.0)
        assert angles[2 + ticks] > 0.05
    np.testing.assert_allclose(coarse, fine, atol=0.02)
