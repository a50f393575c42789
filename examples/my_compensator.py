"""A plug-in compensator for `simcar drive|compare --compensator examples/my_compensator.py:LeadCompensator`.

Lead on the nominal command: over a dead time D the command moves by about
(d cmd/dt)·D, so send that much of it early, u = gain · (d cmd/dt) · D. No model,
no training; the interface is documented in simcar/integrations/plugins.py.
"""
from __future__ import annotations

import math


class LeadCompensator:
    name = "lead"

    def __init__(self, cfg, gain: float = 0.8) -> None:
        self.dead_time_s = 0.0 if cfg.actuator.ideal else cfg.actuator.dead_time_s
        self.period_s = cfg.control.control_period_s
        self.gain = gain
        self.reset()

    def reset(self) -> None:
        """Called before each run."""
        self.previous_cmd_rad = None

    def compensate(self, row: dict[str, float]) -> tuple[float, float]:
        """(compensation rad at the steering wheel, predicted error rad or NaN) for this 20 Hz tick."""
        cmd = row["steering_wheel_angle_cmd_nominal"]
        rate_rad_s = 0.0 if self.previous_cmd_rad is None else (cmd - self.previous_cmd_rad) / self.period_s
        self.previous_cmd_rad = cmd
        return self.gain * rate_rad_s * self.dead_time_s, math.nan
