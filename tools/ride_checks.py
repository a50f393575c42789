"""The ride checks of the two running gears, side by side: the rigid car (sphere wheels on PyBullet's
contacts) and the raycast car (a ray and a spring-damper strut per wheel).

Per car, at the default config otherwise:
- crest_road and rfs_slope at 30 km/h with the default tracker: vertical specific force std (m/s^2),
  lateral acceleration above 1 Hz (std of a_y minus its 1 s moving mean, m/s^2), front-left load
  std / mean, the lowest tyre load (N) and the control ticks with a wheel unloaded, over the run
  less its first and last second (the car placed on the road, the car running off its end);
- the skidpad (50 m circle) at 30 km/h: roll gradient (deg/g, mean roll per mean a_y);
- constant steer on the 50 m circle at 25 and 45 km/h (ideal actuator): understeer gradient (deg/g)
  with the tyres' loads from the car and fixed at their static values;
- a 0.5 m/s sideways kick at a standstill, brakes on: the time until the sideways speed stays
  below 0.05 m/s (s) and its sign reversals in 3 s;
- parked, the steering reference ramped 0 -> 3 rad in 1 s: the EPS demand it takes (N m, peak)
  and where the column ends up (rad) 1 s later.
Run: `.venv/bin/python tools/ride_checks.py [--out runs/ride_checks.json]`; prints a Markdown table.
"""
import argparse
from pathlib import Path

from simcar.config import SimConfig
from simcar.experiments.ride import parked_steer, road_ride, roll_gradient_deg_per_g, standstill_kick
from simcar.experiments.skidpad import constant_steer_understeer
from simcar.output.json_format import write_json

CARS = ("rigid", "raycast")
IDEAL_ACTUATOR = SimConfig().replace("actuator", model="dead_time", ideal=True).replace("vehicle", tyre_model="fiala")
"""Steering held by the joints (no EPS, no dead time): the car alone, for the constant-steer checks."""


def check(name: str) -> dict:
    cfg = SimConfig().replace("vehicle", suspension=name)
    ideal = IDEAL_ACTUATOR.replace("vehicle", suspension=name)
    out = {"crest_road": road_ride(cfg, "crest_road", 30.0), "rfs_slope": road_ride(cfg, "rfs_slope", 30.0),
           "roll_gradient_deg_per_g": roll_gradient_deg_per_g(cfg)}
    for kmh in (25, 45):
        out[f"understeer_{kmh}kmh_deg_per_g"] = float(constant_steer_understeer(ideal, kmh)[0])
        if name == "raycast":
            static = ideal.replace("vehicle", tyre_loads="static")
            out[f"understeer_{kmh}kmh_static_loads_deg_per_g"] = float(constant_steer_understeer(static, kmh)[0])
    out["standstill_kick"] = standstill_kick(cfg)
    out["parked_steer"] = parked_steer(cfg)
    return out


def table(results: dict) -> str:
    rows = []
    for road in ("crest_road", "rfs_slope"):
        for key, label, fmt in (("vertical_std_m_s2", "vertical specific force std (m/s^2)", "{:.3f}"),
                                ("lateral_hf_std_m_s2", "lateral accel. above 1 Hz, std (m/s^2)", "{:.4f}"),
                                ("front_load_std_over_mean", "front-left load std / mean", "{:.3f}"),
                                ("min_load_n", "lowest tyre load (N)", "{:.0f}"),
                                ("ticks_with_a_wheel_unloaded", "ticks with a wheel unloaded", "{}"),
                                ("max_lateral_error_m", "max lateral error (m)", "{:.4f}")):
            rows.append((f"{road} 30 km/h: {label}", *(fmt.format(results[c][road][key]) for c in CARS)))
    rows.append(("skidpad 30 km/h: roll gradient (deg/g)", *(f"{results[c]['roll_gradient_deg_per_g']:.2f}" for c in CARS)))
    for kmh in (25, 45):
        rows.append((f"understeer, 50 m circle, {kmh} km/h (deg/g)",
                     *(f"{results[c][f'understeer_{kmh}kmh_deg_per_g']:.3f}" for c in CARS)))
        rows.append(("  the same with static tyre loads (deg/g)", "-",
                     f"{results['raycast'][f'understeer_{kmh}kmh_static_loads_deg_per_g']:.3f}"))
    rows.append(("sideways kick at rest: settled within (s)",
                 *(f"{results[c]['standstill_kick']['settle_s']:.2f}" for c in CARS)))
    rows.append(("sideways kick at rest: reversals in 3 s", *(str(results[c]['standstill_kick']['reversals']) for c in CARS)))
    rows.append(("parked, 0 -> 3 rad: peak EPS demand (N m)", *(f"{results[c]['parked_steer']['peak_demand_nm']:.2f}" for c in CARS)))
    rows.append(("parked, 0 -> 3 rad: column angle after 2 s (rad)", *(f"{results[c]['parked_steer']['final_angle_rad']:.2f}" for c in CARS)))
    lines = ["| check | rigid | raycast |", "|---|---|---|"] + [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="runs/ride_checks.json")
    args = parser.parse_args()
    results = {name: check(name) for name in CARS}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, results)
    print(table(results))


if __name__ == "__main__":
    main()
