"""The PyBullet car on a track's road, in a physics client of its own that closes itself."""
from __future__ import annotations

import math

import pybullet as p

from simcar.constants import GRAVITY_M_S2
from simcar.config import SimConfig
from simcar.plant.road import build_world
from simcar.plant.tracks import Track
from simcar.plant.vehicle import Vehicle


class PyBulletPlant:
    """The MKZ on `track` at its start, rolling at `start_speed_m_s`; a `Plant`.

    `step` runs `cfg.physics_steps_per_tick` physics steps (80 Hz by default): with no
    Python between them for the "contact" tyres, through `Vehicle.physics_step` (tyre forces,
    EPS) for the "fiala" tyres. Bullet integrates each physics step in `[control] solver_substeps`
    equal substeps (480 Hz by default) with the forces of that step held. `eps` is the EPS column (None without one). Use as a context
    manager, or call `close`. `visual` adds the road's pictures (visual-only bodies: the physics
    is the same), for a GUI window; `options` go to `pybullet.connect`.
    """

    def __init__(self, track: Track, cfg: SimConfig, start_speed_m_s: float, *, mode: int = p.DIRECT,
                 visual: bool = False, options: str = "") -> None:
        # with options, pybullet prints 'argv[0]=' on stdout: pass them only when there are some
        self.client = p.connect(mode, options=options) if options else p.connect(mode)
        try:
            c = self.client
            if mode == p.GUI:   # no drawing while the scene is built (minutes on a software renderer)
                p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 0, physicsClientId=c)
            p.setGravity(0, 0, -GRAVITY_M_S2, physicsClientId=c)
            p.setTimeStep(1.0 / cfg.control.physics_hz, physicsClientId=c)
            p.setPhysicsEngineParameter(enableConeFriction=0, deterministicOverlappingPairs=1,
                                        numSubSteps=cfg.control.solver_substeps, physicsClientId=c)
            build_world(c, track, cfg.vehicle.tyre_friction, visual=visual)
            start_pitch_rad = math.atan(float(track.grade[0]))
            self.vehicle = Vehicle(c, cfg, track.xyz[0], float(track.heading_rad[0]), start_pitch_rad,
                                   start_speed_m_s)
            if mode == p.GUI:
                p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 1, physicsClientId=c)
        except BaseException:
            p.disconnect(self.client)
            raise
        self._steps_per_tick = cfg.physics_steps_per_tick
        car = self.vehicle
        self.read_state = car.read_state
        self.specific_force_m_s2 = car.specific_force_m_s2
        self.apply_steering = car.apply_steering
        self.apply_drive = car.apply_drive
        self.eps = car.eps
        self._open = True

    def step(self) -> None:
        """One control period of physics."""
        if self.vehicle.tyres:
            physics_step = self.vehicle.physics_step
            for _ in range(self._steps_per_tick):
                physics_step()
            return
        step, c = p.stepSimulation, self.client
        for _ in range(self._steps_per_tick):
            step(physicsClientId=c)

    def close(self) -> None:
        if self._open:
            self._open = False
            p.disconnect(self.client)

    def __enter__(self) -> "PyBulletPlant":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
