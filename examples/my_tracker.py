"""A plug-in tracker for `simcar drive|compare --tracker examples/my_tracker.py:PurePursuit`.

Classic pure pursuit, no curvature feedforward: aim at the path point a lookahead
Ld = max(min_lookahead_m, lookahead_time_s * v) ahead and command the arc through it,
curvature 2 y_target / Ld^2 (y_target: the point's offset to the left of the car).
The interface is documented in simcar/integrations/plugins.py.
"""
from __future__ import annotations

import math


class PurePursuit:
    name = "pure pursuit"

    def __init__(self, track, speed_override_m_s=None, speed_scale: float = 1.0, lookahead_time_s: float = 1.0,
                 min_lookahead_m: float = 4.0) -> None:
        self.track, self.speed_override_m_s, self.speed_scale = track, speed_override_m_s, speed_scale
        self.lookahead_time_s, self.min_lookahead_m = lookahead_time_s, min_lookahead_m

    def plan(self, s_m: float, lateral_error_m: float, heading_error_rad: float,
             speed_m_s: float) -> tuple[float, float]:
        """(v_des m/s, yaw_rate_des rad/s) for the rear axle at arc length s_m with these path errors."""
        track = self.track
        v_des = self.speed_override_m_s or self.speed_scale * track.speed_at(s_m + max(speed_m_s, 1.0))
        ld = max(self.min_lookahead_m, self.lookahead_time_s * speed_m_s)
        x0, y0, _ = track.point_at(s_m)
        path_heading = track.heading_at(s_m)
        car_x = x0 - math.sin(path_heading) * lateral_error_m          # + lateral error: left of the path
        car_y = y0 + math.cos(path_heading) * lateral_error_m
        car_heading = path_heading + heading_error_rad
        tx, ty, _ = track.point_at(s_m + ld)
        y_target = -math.sin(car_heading) * (tx - car_x) + math.cos(car_heading) * (ty - car_y)
        return v_des, v_des * 2.0 * y_target / (ld * ld)
