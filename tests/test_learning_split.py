"""The collection plan, the split by whole run and the closed-loop training target."""
import numpy as np

from simcar.experiments.collect import (DEFAULT_MINUTES, DEFAULT_TRACKS, TEST_SPEED_SCALES, TRAIN_SPEED_SCALES,
                                        expected_rows, plan_runs, runs_for_minutes)
from simcar.experiments.compare import MAX_PLANTS
from simcar.experiments.tuning import TUNING_PLANTS
from simcar.learn.nn.data import run_splits, split_summary, split_windows, target_error
from simcar.learn.nn.synthetic import synth_logs
from simcar.logs import Log
from simcar.plant.tracks import builtin_names_by_role

PERIOD = 0.05


def _default_plan():
    runs = runs_for_minutes(list(DEFAULT_TRACKS), DEFAULT_MINUTES, PERIOD)
    return plan_runs(list(DEFAULT_TRACKS), runs, seed=0)


def test_default_collection_plans_at_least_30000_samples_on_training_roads_only():
    plan = _default_plan()
    assert set(DEFAULT_TRACKS) <= set(builtin_names_by_role("training"))
    assert not set(s.track for s in plan) & set(builtin_names_by_role("evaluation"))
    assert sum(expected_rows(s, PERIOD) for s in plan) >= 30000
    assert sum(expected_rows(s, PERIOD) for s in plan if s.split == "train") >= 20000


def test_test_runs_share_no_seed_or_speed_scale_with_training_or_validation_runs():
    for seed in (0, 1, 7):
        plan = plan_runs(list(DEFAULT_TRACKS), 12, seed)
        test = [s for s in plan if s.split == "test"]
        rest = [s for s in plan if s.split != "test"]
        assert test and any(s.split == "val" for s in rest)
        assert not {s.seed for s in test} & {s.seed for s in rest}
        assert not {s.speed_scale for s in test} & {s.speed_scale for s in rest}
        assert {s.speed_scale for s in test} <= set(TEST_SPEED_SCALES)
        # off the tuning rule's speed scales and seeds
        assert not {s.speed_scale for s in plan} & {0.9, 1.1} and max(s.seed for s in plan) < 1000
        assert len({s.file_name for s in plan}) == len(plan)
    assert set(TRAIN_SPEED_SCALES).isdisjoint(TEST_SPEED_SCALES)


def test_a_varied_collection_drives_a_car_a_run_and_tests_on_cars_it_never_trained_on():
    plan = plan_runs(list(DEFAULT_TRACKS), 12, 0, varied=True)
    plants = [s.plant for s in plan]
    assert None not in plants and len(set(plants)) == len(plan)
    test = {s.plant for s in plan if s.split == "test"}
    assert test and not test & {s.plant for s in plan if s.split != "test"}
    assert min(plants) >= MAX_PLANTS and not set(plants) & set(TUNING_PLANTS)
    assert [s.seed for s in plan] == [s.seed for s in plan_runs(list(DEFAULT_TRACKS), 12, 0)]   # the same noise
    assert {s.plant for s in plan_runs(list(DEFAULT_TRACKS), 12, 0)} == {None}


def _logs_with_splits(splits, seeds, scales):
    logs = synth_logs(len(splits), 300)
    for lg, sp, seed, sc in zip(logs, splits, seeds, scales):
        lg.meta.update(split=sp, seed=seed, speed_scale=sc)
    return logs


def test_split_by_run_puts_every_log_whole_into_its_named_split():
    logs = _logs_with_splits(["train", "train", "val", "test"], [1, 2, 3, 600], [1.0, 0.8, 1.0, 0.85])
    splits, by = run_splits(logs)
    assert by == "run" and splits == ["train", "train", "val", "test"]
    blocks = split_windows(logs, ("vx",), 3, 0, 4)
    assert set(np.unique(blocks["test"].log_index)) == {3} and set(np.unique(blocks["val"].log_index)) == {2}
    assert set(np.unique(blocks["train"].log_index)) == {0, 1}
    summary = split_summary(logs, splits)
    assert summary["test_seeds_disjoint"] and summary["test_speed_scales_disjoint"]
    # a test run at a training speed scale is reported, not hidden
    bad = _logs_with_splits(["train", "val", "test"], [1, 2, 3], [1.0, 0.8, 1.0])
    assert not split_summary(bad, run_splits(bad)[0])["test_speed_scales_disjoint"]


def test_logs_without_split_metadata_are_dealt_out_whole_and_one_log_is_cut_in_blocks():
    splits, by = run_splits(synth_logs(8, 200))
    assert by == "run" and splits == ["train"] * 5 + ["val", "test", "train"]
    assert run_splits(synth_logs(3, 200))[0] == ["train", "val", "test"]
    assert run_splits(synth_logs(1, 200)) == (["block"], "block")


def test_closed_loop_target_is_the_error_of_the_nominal_command_alone():
    """A pure D-tick delay line with a disturbance: measured(t) = cmd(t - D) + d(t), cmd = nominal + u.
    Whatever u is sent, the target must be nominal(t) - nominal(t - D) - d(t)."""
    rng = np.random.default_rng(3)
    n, delay = 400, 4
    t = np.arange(n) * PERIOD
    nominal = np.sin(0.7 * t) + 0.3 * np.sin(2.3 * t)
    d = 0.02 * rng.standard_normal(n)
    u = 0.5 * rng.standard_normal(n)
    cmd = nominal + u
    measured = np.concatenate([np.zeros(delay), cmd[:-delay]]) + d
    cols = {"t": t, "steering_wheel_angle_cmd_nominal": nominal, "steering_wheel_angle": measured,
            "compensation": u}
    log = Log(cols, {"control_period_s": PERIOD, "actuator_effective_delay_s": delay * PERIOD})
    truth = nominal - np.concatenate([np.zeros(delay), nominal[:-delay]]) - d
    np.testing.assert_allclose(target_error(log, 99)[delay:], truth[delay:], atol=1e-12)
    # without compensation the target is the plain error
    plain = Log(dict(cols, compensation=np.zeros(n)), log.meta)
    np.testing.assert_allclose(target_error(plain, 4), nominal - measured)
