"""Closed-loop skidpad: drive the built-in 50 m circle (track `skidpad`) at fixed speeds with the
default tracker and plant, and print the understeer gradient measured from outside: the mean
steering-wheel angle over the steady part of the circle, as a road-wheel angle, beyond L / R for
the radius the car actually drove (R = vx / yaw rate), per lateral acceleration (deg/g).
Run: `.venv/bin/python tools/skidpad.py [--speeds 30 40 50 60] [--config F.toml]`.
"""
import argparse

from simcar.config import load_config
from simcar.experiments.skidpad import skidpad_understeer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[30.0, 40.0, 50.0, 55.0, 60.0, 65.0])
    parser.add_argument("--config", default=None)
    parser.add_argument("--rear-stiffness", type=float, default=None,
                        help="override [vehicle] cornering_stiffness_rear_n_rad (N/rad)")
    args = parser.parse_args()
    cfg = load_config(args.config)
    if args.rear_stiffness is not None:
        cfg = cfg.replace("vehicle", cornering_stiffness_rear_n_rad=args.rear_stiffness)
    print("speed_kmh  status     radius_m  ay_m_s2  understeer_deg_g  max_lateral_error_m")
    for kmh in args.speeds:
        r = skidpad_understeer(cfg, kmh)
        print(f"{kmh:9.0f}  {r['status']:<9}  {r['radius_m']:8.2f}  {r['ay_m_s2']:7.2f}  "
              f"{r['understeer_deg_per_g']:16.2f}  {r['max_lateral_error_m']:19.3f}", flush=True)


if __name__ == "__main__":
    main()
