"""The PyBullet car on a track's road, in a physics client of its own that closes itself."""
from __future__ import annotations

import math

import pybullet as p

from simcar.constants import GRAVITY_M_S2
from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.plant.road import build_world
from simcar.plant.tracks import Track
from simcar.plant.vehicle import Vehicle
from simcar.plant.world import PRESSURE_CENTRE_AHEAD_OF_COM_M, Wind, draw_plant


class PyBulletPlant:
    """The MKZ on `track` at its start, rolling at `start_speed_m_s`; a `Plant`.

    `step` runs `cfg.physics_steps_per_tick` physics steps (80 Hz by default): with no
    Python between them for the "contact" tyres, through `Vehicle.physics_step` (tyre forces,
    EPS) for the "fiala" tyres. Bullet integrates each physics step in `[control] solver_substeps`
    equal substeps (480 Hz by default) with the forces of that step held. `eps` is the EPS column (None without one). Use as a context
    manager, or call `close`. `visual` adds the road's pictures (visual-only bodies: the physics
    is the same), for a GUI window; `options` go to `pybullet.connect`.

    The car is `[world]`'s draw (`draw`, a simcar.plant.world.PlantDraw; the controllers never see it):
    its tyres and EPS scaled, its payload a real mass fixed to the body, each wheel's friction the road's
    where that wheel is (read once per control period), the wind's side force at its centre of pressure
    (its gusts advanced once per control period, the force held over the physics steps).
    """

    def __init__(self, track: Track, cfg: SimConfig, start_speed_m_s: float, *, mode: int = p.DIRECT,
                 visual: bool = False, options: str = "") -> None:
        # with options, pybullet prints 'argv[0]=' on stdout: pass them only when there are some
        self.draw = draw = draw_plant(cfg.world)
        if not draw.is_nominal and cfg.vehicle.suspension != "raycast":
            raise SimcarError(f'[world] preset "{cfg.world.preset}" (or a wet road) varies the raycast car; set '
                              '[vehicle] suspension = "raycast" or [world] preset = "nominal"')
        cfg = draw.plant_config(cfg)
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
                                   track.start_roll_rad, start_speed_m_s)
            if draw.payload_kg > 0.0:
                self.vehicle.add_payload(draw.payload_kg, draw.payload_ahead_of_com_m)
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
        self._track = track
        self._tyre_friction = cfg.vehicle.tyre_friction
        self._s_hint_m = 0.0
        self._wind = Wind(draw, cfg.world.seed, cfg.run.seed, cfg.control.control_period_s)
        self._varied = not draw.is_nominal
        if self._varied:
            self._set_friction((draw.road_friction,) * 4)
        self._open = True

    def step(self) -> None:
        """One control period of physics."""
        if self.vehicle.tyres:
            physics_step = self.vehicle.physics_step
            if self._varied:
                wind = self._world_forces()
                for _ in range(self._steps_per_tick):
                    if wind is not None:
                        p.applyExternalForce(self.vehicle.body, -1, *wind, p.WORLD_FRAME, physicsClientId=self.client)
                    physics_step()
                return
            for _ in range(self._steps_per_tick):
                physics_step()
            return
        step, c = p.stepSimulation, self.client
        for _ in range(self._steps_per_tick):
            step(physicsClientId=c)

    def _world_forces(self):
        """The draw's friction under each wheel for the period to come, and the wind's (force, point), world
        frame, or None in still air."""
        car, draw = self.vehicle, self.draw
        c = self.client
        xyz, q = p.getBasePositionAndOrientation(car.body, physicsClientId=c)
        yaw = p.getEulerFromQuaternion(q)[2]
        if draw.wet_from_m >= 0.0 or draw.split_friction >= 0.0:   # else the road's everywhere (set once)
            back = car.com_offset_m[0]   # the base frame's origin (centre of mass) ahead of the rear axle
            axle = (xyz[0] - back * math.cos(yaw), xyz[1] - back * math.sin(yaw))
            s_rear, _ = self._track.project(axle[0], axle[1], self._s_hint_m)[:2]
            self._s_hint_m = s_rear
            length = car.params.wheelbase_m
            if draw.split_friction < 0.0:   # the axles' distances tell
                front, rear = draw.road_friction_at(s_rear + length), draw.road_friction_at(s_rear)
                self._set_friction((front, front, rear, rear))
            else:   # each wheel where it is: fl, fr, rl, rr
                cy, sy, half = math.cos(yaw), math.sin(yaw), 0.5 * car.params.track_m
                roads = []
                for ahead, left in ((length, half), (length, -half), (0.0, half), (0.0, -half)):
                    s, lateral, _ = self._track.project(axle[0] + ahead * cy - left * sy,
                                                        axle[1] + ahead * sy + left * cy, s_rear + ahead)
                    roads.append(draw.road_friction_at(s, lateral))
                self._set_friction(tuple(roads))
        if not self._wind.active:
            return None
        self._wind.advance()
        lin, _ = p.getBaseVelocity(car.body, physicsClientId=c)
        f = self._wind.side_force_n((lin[0], lin[1]), yaw)
        cy, sy = math.cos(yaw), math.sin(yaw)
        point = (xyz[0] + PRESSURE_CENTRE_AHEAD_OF_COM_M * cy, xyz[1] + PRESSURE_CENTRE_AHEAD_OF_COM_M * sy, xyz[2])
        return (-sy * f, cy * f, 0.0), point

    def _set_friction(self, roads: tuple[float, float, float, float]) -> None:
        """Each wheel's peak friction: the tyre's, its axle's grip scale and the road's under it (fl, fr, rl, rr)."""
        mu, draw = self._tyre_friction, self.draw
        grips = (draw.grip_scale_front, draw.grip_scale_front, draw.grip_scale_rear, draw.grip_scale_rear)
        self.vehicle.gear.friction = [mu * grip * road for grip, road in zip(grips, roads)]

    def close(self) -> None:
        if self._open:
            self._open = False
            p.disconnect(self.client)

    def __enter__(self) -> "PyBulletPlant":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
