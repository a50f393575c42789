"""summary.md of `simcar analyze`: our Table I, feature ranking, Fig 6 and Fig 7 numbers beside the paper's."""
from __future__ import annotations

from typing import Any


from simcar.output.table_cells import cell
from simcar.learn.nn.data import FEATURE_PRESETS, NOMINAL

PAPER = {
    "table1": [("Steering wheel angle", 117.383, 47.80), ("Velocity (x axis)", 116.385, 47.39),
               ("Steering wheel torque", 11.674, 4.75), ("Turning radius", 0.033, 0.01),
               ("Linear acceleration (x,y,z)", 0.032, 0.01), ("Velocity (y,z)", 0.03, 0.01),
               ("Angular velocity (x,y,z)", 0.027, 0.01), ("Front right wheel speed", 0.021, 0.01),
               ("Front left wheel speed", 0.004, 0.00), ("Rear right wheel speed", 0.004, 0.00),
               ("Rear left wheel speed", 0.001, 0.00)],
    "rmse_straight": 0.0581, "rmse_curve": 0.3218, "rmse_total": 0.254,
    "tau_hat": 0.2, "rmse_at_tau_hat": 0.0713, "delay_share": 0.713,
}
"""The paper's section III.B numbers."""


def summary_markdown(result: dict[str, Any]) -> str:
    """summary.md: our Table I, ranking, Fig 6 and Fig 7 numbers beside the paper's."""
    d, raw, std, rank = result["delay"], result["pca_raw"], result["pca_standardised"], result["ranking"]
    support = result["preset_support"]
    lines = [f"# simcar analyze: {result['n_logs']} logs, {result['n_rows']} rows at "
             f"{d['sample_period_s']:g} s", "",
             "## Table I: PCA contribution rates", "",
             "Raw covariance (the paper's way: units decide the ranking) and standardised features. "
             "Each component is named after its largest-loading feature.", "",
             "| # | feature (raw) | eigenvalue | Cr | feature (standardised) | eigenvalue | Cr | paper feature | paper eigenvalue | paper Cr |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for i, (r, s) in enumerate(zip(raw["rows"], std["rows"])):
        p = PAPER["table1"][i] if i < len(PAPER["table1"]) else ("", None, None)
        lines.append(f"| {i + 1} | {r['feature']} | {r['eigenvalue']:.4g} | {100 * r['cr']:.2f} % | {s['feature']} | "
                     f"{s['eigenvalue']:.4g} | {100 * s['cr']:.2f} % | {p[0]} | {'' if p[1] is None else p[1]} | "
                     f"{'' if p[2] is None else f'{p[2]:.2f} %'} |")
    lines += ["", f"Raw PCA selects **{', '.join(raw['selected'])}** (paper: steering wheel angle, velocity x, "
              f"steering wheel torque); standardised PCA selects {', '.join(std['selected'])} and needs "
              f"{std['components_for_95']} components for 95 % of the variance (raw: {raw['components_for_95']})."
              + (f" Not in every log, so left out: {', '.join(raw['absent'])}." if raw["absent"] else ""), "",
              "Feature presets these logs support: " + "; ".join(
                  f"`{k}` {'yes' if not v else 'no, lacks ' + ', '.join(v)}" for k, v in support.items()), ""]
    lines += _ranking_markdown(rank) + _delay_markdown(d)
    return "\n".join(lines)


def _ranking_markdown(rank: dict[str, Any] | None) -> list[str]:
    if rank is None:
        return ["## Features ranked by information about e(t + tau)", "",
                f"Skipped: a log lacks the nominal command {NOMINAL}, so e(t+tau) cannot be formed "
                "(import with --nominal cmd or twist).", ""]
    lines = [f"## Features ranked by information about e(t + {rank['horizon_ticks']} ticks)", "",
              f"`tap R^2`: linear least squares of e(t+tau) on the feature's last {rank['taps']} values. "
              "`MI`: binned mutual information of the current value with e(t+tau), nats.", "",
              "| feature | tap R^2 | abs corr | MI (nats) |", "|---|---|---|---|"]
    lines += [f"| {r['feature']} | {r['tap_r2']:.3f} | {r['abs_corr']:.3f} | {r['mutual_information']:.3f} |"
              for r in rank["rows"]]
    lines += ["", "Feature presets, joint tap-model R^2: " +
              ", ".join(f"`{k}` ({', '.join(FEATURE_PRESETS[k])}) {v:.3f}" for k, v in rank["preset_tap_r2"].items()),
              "", f"The trainer's default preset is `default` ({', '.join(FEATURE_PRESETS['default'])}): the "
              "nominal command's history and what the planner knows of the path ahead. It carries the "
              "information about the future error (where the command is going over the delay) without the "
              "measured steering angle, which in closed loop would feed the predictor its own compensation "
              "back through the actuator (docs/design.md, Pitfalls). `--features paper` trains on the "
              "paper's PCA selection.", ""]
    return lines


def _delay_markdown(d: dict[str, Any]) -> list[str]:
    return ["## Fig 6: command vs measured steering-wheel angle", "",
              "| RMSE (rad) | ours | paper |", "|---|---|---|",
              f"| straight, abs(cmd) <= 0.2 rad ({d['n_straight']} rows) | {cell(d['rmse_straight'], '.4f')} | {PAPER['rmse_straight']} |",
              f"| curve, abs(cmd) > 0.2 rad ({d['n_curve']} rows) | {cell(d['rmse_curve'], '.4f')} | {PAPER['rmse_curve']} |",
              f"| total | {cell(d['rmse_total'], '.4f')} | {PAPER['rmse_total']} |", "",
              "## Fig 7: delay sweep", "",
              "| | ours | paper |", "|---|---|---|",
              f"| tau_hat (s) | {d['tau_hat']:.2f} (parabolic {d['tau_hat_refined']:.3f}) | {PAPER['tau_hat']} |",
              f"| actuator effective delay, dead time + lag (s) | {cell(d['actuator_delay_s'])} | |",
              f"| RMSE(0) (rad) | {d['rmse_at_zero']:.4f} | |",
              f"| RMSE(tau_hat) (rad) | {d['rmse_at_tau_hat']:.4f} | {PAPER['rmse_at_tau_hat']} |",
              f"| delay share 1 - RMSE(tau_hat)/RMSE(0) | {100 * d['delay_share']:.1f} % | {100 * PAPER['delay_share']:.1f} % |",
              "", "Figures: fig6_steering.png, fig7_delay.png. Every number: analysis.json.", ""]
