"""The delayed steering actuator: steering-wheel angle command in, angle out.

Pure Python/NumPy, no PyBullet. Per control period T the command is held and
the actuator is integrated in `substeps` steps of dt = T / substeps:

dead time (FIFO at dt resolution) -> rate limit -> first-order lag (exact,
exp(-dt/tau)) -> backlash (dead band) -> angle limit, then plus a coloured
Ornstein-Uhlenbeck disturbance (exact, per period) = true angle (clipped to the
limit again); measured angle = true angle + white noise (not clipped: a sensor
does not know the end stop).

Timing, defined against the ideal actuator: the dynamics over a substep
[t_j, t_j + dt) are driven by the command held at t_j - dead_time (for a dead
time of zero, the command of this period). The delayed actuator's output is
therefore the zero-dead-time actuator's output shifted by exactly `dead_time_s`
(rounded to the substep dt = T / substeps), whatever the rate limit, lag and
backlash. With those off, the angle returned by the call at tick k is the
command of tick k - n, n = dead_time / T, where the ideal actuator returns the
command of tick k: a step commanded at tick k is returned n calls later.

With `model = "eps"` the actuator is only the dead time and the random part:
`step` returns the delayed command at the period's end plus the OU disturbance
(`eps_disturbance_std_rad`), the reference of the plant's EPS column
(simcar.plant.eps, which runs at the physics rate and takes the FIFO's switch
point within the period from `dead_time_substeps`); lag and backlash are
unused, the rate limit is the EPS motor's top speed, and `measure` adds the
sensor noise to the angle the EPS reached.

Commands beyond the angle limit are saturated on entry (the actuator's own
target limit, which also keeps the state finite for any finite command); a
NaN or inf command holds the previous command and is counted.
"""
from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from simcar.config import ActuatorParams
from simcar.errors import SimcarError


def dead_time_substeps(params: ActuatorParams, control_period_s: float) -> int:
    """The dead time in substeps of control_period_s / substeps, as the FIFO holds it."""
    return int(round(params.dead_time_s / (control_period_s / params.substeps)))


class SteeringActuator(Protocol):
    """What the loop drives: a steering actuator at the steering wheel (rad), stepped once per control
    period. `make_actuator` builds the one for `[actuator] model`."""

    rejected_commands: int

    def reset(self, swa_rad: float = 0.0) -> None:
        """Rest at `swa_rad`, as if it had been commanded forever."""
        ...

    def step(self, cmd_swa_rad: float) -> tuple[float, float]:
        """(true angle at the period's end, what the sensor reads) for the command of this tick."""
        ...

    def measure(self, angle_rad: float) -> float:
        """What the angle sensor reads for the true angle `angle_rad`."""
        ...

    @property
    def dead_time_s(self) -> float: ...

    @property
    def effective_delay_s(self) -> float: ...


def make_actuator(params: ActuatorParams, control_period_s: float, rng: np.random.Generator) -> SteeringActuator:
    """The actuator of `params.model`: DeadTimeActuator ("dead_time") or EpsReference ("eps")."""
    return (EpsReference if params.model == "eps" else DeadTimeActuator)(params, control_period_s, rng)


class _DelayedCommand:
    """What both models share: the command's dead time (a FIFO of substeps), the angle limit, the
    coloured disturbance and the sensor noise.

    Parameters
    ----------
    params : ActuatorParams
        Dead time, lag, limits, backlash, disturbance and noise.
    control_period_s : float
        Period T between calls of `step` (s).
    rng : numpy.random.Generator
        The only source of randomness (disturbance and measurement noise).
    """

    def __init__(self, params: ActuatorParams, control_period_s: float, rng: np.random.Generator):
        if not control_period_s > 0 or not math.isfinite(control_period_s):
            raise SimcarError(f"control_period_s must be finite and > 0, got {control_period_s!r}")
        self.params = params
        self._rng = rng
        self._ideal = bool(params.ideal)
        self._max_rad = float(params.max_swa_rad)
        self._substeps = int(params.substeps)
        dt_s = control_period_s / self._substeps
        self._dead_substeps = dead_time_substeps(params, control_period_s)
        self._dead_time_s = self._dead_substeps * dt_s
        # a dead time of D substeps reads the command pushed D substeps ago
        self._fifo_len = self._dead_substeps
        self._fifo = [0.0] * self._fifo_len
        self._max_step_rad = float(params.rate_limit_rad_s) * dt_s
        self._lag_keep = math.exp(-dt_s / params.lag_tau_s) if params.lag_tau_s > 0 else 0.0
        self._half_backlash_rad = 0.5 * float(params.backlash_rad)
        std = self._disturbance_std_rad(params)
        self._dist_keep = math.exp(-control_period_s / params.disturbance_corr_time_s)
        self._dist_kick_rad = std * math.sqrt(1.0 - self._dist_keep ** 2)
        self._noise_std_rad = float(params.measurement_noise_std_rad)
        self.rejected_commands = 0
        self.reset(0.0)

    def _disturbance_std_rad(self, params: ActuatorParams) -> float:
        """The disturbance's standard deviation (rad) of this model."""
        return float(params.disturbance_std_rad)

    def reset(self, swa_rad: float = 0.0) -> None:
        """Rest at `swa_rad` (clipped to the limit), as if it had been commanded forever.

        The disturbance restarts at zero and `rejected_commands` at 0; the
        generator is not reseeded.
        """
        swa_rad = float(swa_rad)
        if not math.isfinite(swa_rad):
            raise SimcarError(f"reset angle must be finite, got {swa_rad!r}")
        swa_rad = min(max(swa_rad, -self._max_rad), self._max_rad)
        for i in range(self._fifo_len):
            self._fifo[i] = swa_rad
        self._head = 0
        self._last_cmd_rad = swa_rad
        self._rate_out_rad = swa_rad
        self._lag_out_rad = swa_rad
        self._backlash_out_rad = swa_rad
        self._dist_rad = 0.0
        self.rejected_commands = 0

    def _accept(self, cmd_swa_rad: float) -> float:
        """The command saturated to the angle limit; a NaN or inf one holds the last and is counted."""
        cmd = float(cmd_swa_rad)
        if math.isfinite(cmd):
            lim = self._max_rad
            cmd = lim if cmd > lim else (-lim if cmd < -lim else cmd)
            self._last_cmd_rad = cmd
        else:
            self.rejected_commands += 1
            cmd = self._last_cmd_rad
        return cmd

    def _through_dead_time(self, cmd: float) -> float:
        """One substep of the dead time's FIFO: push `cmd`, return the command pushed D substeps ago
        (`cmd` itself without a dead time)."""
        if not self._fifo_len:
            return cmd
        head = self._head
        delayed = self._fifo[head]
        self._fifo[head] = cmd
        head += 1
        self._head = 0 if head == self._fifo_len else head
        return delayed

    def _finish(self, out_rad: float) -> tuple[float, float]:
        """(true, measured) from the shaped output: the angle limit, the disturbance, the sensor noise."""
        lim = self._max_rad
        angle = lim if out_rad > lim else (-lim if out_rad < -lim else out_rad)
        if self._dist_kick_rad > 0.0:
            self._dist_rad = self._dist_keep * self._dist_rad + self._dist_kick_rad * self._rng.standard_normal()
            angle += self._dist_rad
            angle = lim if angle > lim else (-lim if angle < -lim else angle)
        measured = angle
        if self._noise_std_rad > 0.0:
            measured += self._noise_std_rad * self._rng.standard_normal()
        return angle, measured

    def measure(self, angle_rad: float) -> float:
        """What the angle sensor reads for the true angle `angle_rad` (the EPS's column angle)."""
        if self._ideal or self._noise_std_rad <= 0.0:
            return angle_rad
        return angle_rad + self._noise_std_rad * self._rng.standard_normal()

    @property
    def dead_time_s(self) -> float:
        """Dead time as simulated, rounded to the substep resolution (s); 0 when ideal."""
        return 0.0 if self._ideal else self._dead_time_s


class DeadTimeActuator(_DelayedCommand):
    """`model = "dead_time"`: dead time -> rate limit -> first-order lag -> backlash -> angle limit, plus
    the disturbance (`disturbance_std_rad`) and the sensor noise (see the module docstring)."""

    def step(self, cmd_swa_rad: float) -> tuple[float, float]:
        """Advance one control period with the command of tick k held.

        Parameters
        ----------
        cmd_swa_rad : float
            Steering-wheel angle command computed at tick k (rad).

        Returns
        -------
        (true_swa_rad, measured_swa_rad) : tuple of float
            The angle at time (k+1)T, applied to the steering joints, and what
            the sensors read at tick k+1.
        """
        cmd = self._accept(cmd_swa_rad)
        if self._ideal:
            return cmd, cmd
        max_step, keep, half_bl = self._max_step_rad, self._lag_keep, self._half_backlash_rad
        rate_out, lag_out, bl_out = self._rate_out_rad, self._lag_out_rad, self._backlash_out_rad
        for _ in range(self._substeps):
            diff = self._through_dead_time(cmd) - rate_out
            rate_out += max_step if diff > max_step else (-max_step if diff < -max_step else diff)
            lag_out = rate_out + keep * (lag_out - rate_out)
            if lag_out - bl_out > half_bl:
                bl_out = lag_out - half_bl
            elif bl_out - lag_out > half_bl:
                bl_out = lag_out + half_bl
        self._rate_out_rad, self._lag_out_rad, self._backlash_out_rad = rate_out, lag_out, bl_out
        return self._finish(bl_out)

    @property
    def effective_delay_s(self) -> float:
        """Low-frequency delay: dead time plus lag time constant (s); 0 when ideal."""
        return 0.0 if self._ideal else self._dead_time_s + float(self.params.lag_tau_s)


class EpsReference(_DelayedCommand):
    """`model = "eps"`: only the dead time and the random part (`eps_disturbance_std_rad`): `step` returns
    the delayed command at the period's end plus the disturbance, the reference of the plant's EPS
    column (simcar.plant.eps); `measure` adds the sensor noise to the angle the EPS reached."""

    def _disturbance_std_rad(self, params: ActuatorParams) -> float:
        return float(params.eps_disturbance_std_rad)

    def step(self, cmd_swa_rad: float) -> tuple[float, float]:
        """(the EPS's reference at the period's end, its reading) for the command of tick k (rad)."""
        cmd = self._accept(cmd_swa_rad)
        if self._ideal:
            return cmd, cmd
        out = self._backlash_out_rad
        for _ in range(self._substeps):
            out = self._through_dead_time(cmd)
        self._backlash_out_rad = out
        return self._finish(out)

    @property
    def effective_delay_s(self) -> float:
        """The dead time (s; the EPS's own lag is the plant's); 0 when ideal."""
        return self.dead_time_s


def oscillation_floor_rad_s(params: ActuatorParams, control_period_s: float) -> float:
    """RMS steering-wheel rate (rad/s) that the disturbance and measurement noise alone give at the
    sensor, sampled every `control_period_s`: the part of the paper's oscillation figure that no
    controller can change. For the discrete OU disturbance d (std s_d, keep a = exp(-T / tau)) and
    white noise (std s_n): Var(d_k - d_k-1) = 2 s_d^2 (1 - a), Var(n_k - n_k-1) = 2 s_n^2. 0 when ideal.
    With model "eps" the disturbance enters the EPS's reference, and the column's Coulomb friction
    holds it against changes smaller than its dead band (0.02 rad by default, twice the
    disturbance's std), so how much of it reaches the sensor depends on the driving; the floor
    is then the measurement noise's part alone.
    """
    if params.ideal:
        return 0.0
    noise_var = 2.0 * params.measurement_noise_std_rad ** 2
    if params.model == "eps":
        return math.sqrt(noise_var) / control_period_s
    keep = math.exp(-control_period_s / params.disturbance_corr_time_s)
    var = 2.0 * params.disturbance_std_rad ** 2 * (1.0 - keep) + noise_var
    return math.sqrt(var) / control_period_s
