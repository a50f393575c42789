"""The compensator in the loop: drive --compensate, the loop compensators, compare's outputs."""
import json

import numpy as np
import pytest

from simcar.experiments.compare import RUNS
from simcar.cli import main
from simcar.config import SimConfig
from simcar.control.compensators import ModelBasedCompensator
from simcar.control.lateral_model import ActuatorModel
from simcar.logs import read_log, read_meta
from simcar.sim import simulate
from simcar.plant.tracks import load_track


def test_compensated_dlc_run_completes_and_logs_compensation_and_prediction(tmp_path, capsys):
    out = tmp_path / "run.parquet"
    assert main(["drive", "--track", "dlc", "--compensate", "--out", str(out), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["status"] == "completed" and metrics["compensator_faults"] == 0
    log = read_log(out)
    pred, comp = log["predicted_error"], log["compensation"]
    warmup = int(np.argmax(np.isfinite(pred)))
    assert 0 < warmup < 20 and np.all(np.isfinite(pred[warmup:]))
    assert np.all(comp[:warmup] == 0.0) and np.max(np.abs(comp)) > 0.05
    cfg = SimConfig().compensator
    assert np.max(np.abs(comp)) <= cfg.max_compensation_rad + 1e-12
    assert np.max(np.abs(np.diff(comp))) <= cfg.max_compensation_rate_rad_s * 0.05 + 1e-9
    np.testing.assert_allclose(log["steering_wheel_angle_cmd"],
                               log["steering_wheel_angle_cmd_nominal"] + comp, atol=1e-12)
    assert read_meta(out)["compensator"] == "learned"


def test_compensate_on_an_ideal_actuator_is_allowed(capsys):
    assert main(["drive", "--track", "dlc", "--no-delay", "--compensate", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "completed"


def test_model_based_compensator_does_nothing_without_delay_and_helps_with_it():
    """Without delay it adds nothing; on a pure dead-time plant with tyres that slip, told that dead time,
    its dynamic-bicycle rollout takes the delayed run back towards the no-delay one."""
    track = load_track("dlc")
    ideal = SimConfig().replace("actuator", ideal=True)
    r = simulate(track, ideal, compensator=ModelBasedCompensator(track, ideal, ActuatorModel(3)))
    assert np.max(np.abs(r.columns["compensation"])) < 1e-9
    cfg = SimConfig().replace("actuator", model="dead_time", dead_time_s=0.2, disturbance_std_rad=0.0)
    base = simulate(track, cfg).metrics["max_abs_lateral_error"]
    told = simulate(track, cfg, compensator=ModelBasedCompensator(track, cfg, ActuatorModel(4))).metrics
    no_delay = simulate(track, ideal).metrics["max_abs_lateral_error"]
    assert told["max_abs_lateral_error"] < base - 0.5 * (base - no_delay)


def test_compare_writes_every_run_over_seeds_with_medians(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--track", "dlc", "--out", str(out), "--seeds", "0-1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["scenario"]["seeds"] == [0, 1]
    for name in RUNS:
        assert read_meta(out / f"{name}.parquet")["compare_run"] == name
        for seed in (0, 1):
            assert read_meta(out / "seeds" / str(seed) / f"{name}.parquet")["seed"] == seed
    assert json.loads((out / "compare.json").read_text()) == data
    table = (out / "compare.md").read_text()
    assert "tracker retuned for the delay" in table and "medians over seeds 0-1" in table
    assert (out / "fig11_path.png").stat().st_size > 10_000 and (out / "fig12_steering.png").stat().st_size > 10_000
    per_seed, med = data["per_seed"], data["median"]
    for seed, s in per_seed.items():
        base, learned = s["baseline"], s["learned"]
        expected = 100 * (learned["max_abs_lateral_error"] - base["max_abs_lateral_error"]) / base["max_abs_lateral_error"]
        assert learned["change_percent"]["max_abs_lateral_error"] == pytest.approx(expected, rel=1e-4)   # JSON: 6 digits
        gap = (base["max_abs_lateral_error"] - learned["max_abs_lateral_error"]) / (
            base["max_abs_lateral_error"] - s["no_delay"]["max_abs_lateral_error"])
        assert learned["gap_closure_percent"]["max_abs_lateral_error"] == pytest.approx(100 * gap, rel=1e-4)
    # the headline is the median over seeds, with the spread beside it
    values = [per_seed[s]["learned"]["max_abs_lateral_error"] for s in per_seed]
    assert med["learned"]["max_abs_lateral_error"] == {"median": pytest.approx(float(np.median(values)), rel=1e-5),
                                                       "p90": pytest.approx(float(np.percentile(values, 90)), rel=1e-5),
                                                       "min": pytest.approx(min(values), rel=1e-5),
                                                       "max": pytest.approx(max(values), rel=1e-5)}
    # the seeds differ (noise), so the spread is real
    assert med["baseline"]["max_abs_lateral_error"]["min"] < med["baseline"]["max_abs_lateral_error"]["max"]
    # the paper's premise: delay hurts tracking and steadiness, and the floor is below the delayed run
    assert med["baseline"]["max_abs_lateral_error"]["median"] > med["no_delay"]["max_abs_lateral_error"]["median"]
    assert med["baseline"]["steering_oscillation"]["median"] > med["no_delay"]["steering_oscillation"]["median"]
    assert 0 < med["baseline"]["oscillation_floor"]["median"] < med["baseline"]["steering_oscillation"]["median"]
    assert med["no_delay"]["oscillation_floor"]["median"] == 0


def test_report_html_embeds_images_and_tables(tmp_path):
    from simcar.output.figures import new_figure, save_figure
    from simcar.experiments.report import write_report

    save_figure(new_figure(2, 2), tmp_path / "fig.png")
    md = "# Title\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n![Fig](fig.png)\n\ntext with `code` and **bold**\n"
    _, html_path = write_report(tmp_path, md, "t")
    html = html_path.read_text()
    assert "<table>" in html and "<td>1</td>" in html and "data:image/png;base64," in html
    assert "<code>code</code>" in html and "<b>bold</b>" in html


def test_seeds_over_two_workers_give_the_runs_of_one_process():
    from simcar.experiments.contenders import ComparisonSpec, run_seeds
    from simcar.resources import default_model_dir
    track = load_track("rfs_straight")
    runs = ("baseline", "learned")
    spec = ComparisonSpec(str(default_model_dir()), runs)
    one = run_seeds(track, SimConfig(), spec, [0, 1])
    two = run_seeds(track, SimConfig(), spec, [0, 1], workers=2)
    for seed in (0, 1):
        for name in runs:
            for col in ("lateral_error", "steering_wheel_angle"):
                assert np.array_equal(one[seed][name].columns[col], two[seed][name].columns[col]), (seed, name, col)
    assert not np.array_equal(one[0]["baseline"].columns["steering_wheel_angle"],
                              one[1]["baseline"].columns["steering_wheel_angle"])   # the seeds differ


def test_the_gain_rules_stored_mpc_compensator_gains_apply_to_the_committed_model_only(tmp_path):
    """compare runs eq. (5) on the MPC at the rule's stored gains with the model they were chosen for (matched
    by its weights' SHA-256, so a copy elsewhere is the same model); another model (a user's --mpc-model, here
    the committed one with one weight changed) at `[compensator]`'s gains, since the rule never scored it."""
    from simcar.experiments.contenders import ComparisonSpec, build_contenders, reference_configs
    from simcar.experiments.tuning import mpc_compensator_gains
    from tiny import copy_and_altered
    from simcar.resources import mpc_model_dir
    cfg = SimConfig().replace("compensator", kp=0.37, ki=0.0, kd=0.0).replace("sensors", preset="ideal")   # the rule's world
    stored = mpc_compensator_gains(reference_configs(cfg)[1], mpc_model_dir())
    assert stored is not None and stored["kp"] != 0.37
    track = load_track("dlc")

    def kp_of(model_dir):
        (run,) = build_contenders(track, cfg, ComparisonSpec(str(mpc_model_dir()), ("mpc_learned",),
                                                             mpc_model_dir=str(model_dir), check_model=False))
        return run.cfg.compensator.kp
    copy_dir, other_dir = copy_and_altered(mpc_model_dir(), tmp_path)
    assert kp_of(mpc_model_dir()) == stored["kp"] and kp_of(copy_dir) == stored["kp"]
    assert kp_of(other_dir) == 0.37
