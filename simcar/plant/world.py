"""The car and road a plant is: one draw of `[world]`'s preset, acting on the plant only.

A real car is never the one its controllers were told: it carries one to four people and luggage,
its tyres' cornering stiffness moves with load, pressure, wear and temperature, the road's grip
drops when it rains, and the wind pushes it sideways. `draw_plant(cfg.world)` gives one such car
(a `PlantDraw`: plant `index` of the preset, the same for the same `[world] seed`); the PyBullet
plant applies it (payload as a real mass, scaled tyres and EPS, per-wheel friction, the wind's
force), and nothing else reads it: trackers, compensators and the estimator keep the car they
were told. Each range's source is in PRESETS.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from simcar.config import WORLD_PRESETS, SimConfig, WorldParams

WORLD_STREAM = 2
"""The draws' scrambled Halton sequence is seeded [world seed, WORLD_STREAM] (the noise's is the run seed)."""
WIND_STREAM = 3
"""The gusts' generator: [world seed, plant index, run seed, WIND_STREAM] (each run its own gusts)."""

AIR_DENSITY_KG_M3 = 1.225
"""ISA sea level."""
FRONTAL_AREA_M2 = 2.3
"""The MKZ's frontal area (a mid-size sedan's, 1.86 m wide x 1.48 m high x ~0.84 fill)."""
SIDE_FORCE_GRADIENT_1_RAD = 2.9
"""d(side-force coefficient)/d(aerodynamic sideslip) of a sedan, on the frontal area (Hucho, Aerodynamics
of Road Vehicles, 4th ed., ch. 4: about 0.05 per degree)."""
PRESSURE_CENTRE_AHEAD_OF_COM_M = 0.25
"""The side force's centre of pressure ahead of the centre of mass: a sedan's yaw-moment gradient
(~0.0075 per degree on area x wheelbase, Hucho) over its side-force gradient puts it ~0.42 m ahead of the
wheelbase's middle, which is 0.2 m behind this car's centre of mass."""
GUST_TIME_CONSTANT_S = 2.0
"""The gusts' correlation time (a Gauss-Markov process; ESDU 85020's near-ground integral scale of ~40 m
passed at 20 m/s)."""

EVERYDAY: dict[str, tuple[float, float]] = {
    # 1-4 occupants beyond the driver and luggage: 75 kg each (ISO 2416: 68 kg + 7 kg luggage) up to the
    # MKZ's ~460 kg payload rating (GVWR 2200 kg, curb 1740 kg)
    "payload_kg": (80.0, 400.0),
    # from the front passenger seat (at the centre of mass) to the rear seats and boot (0.9-2 m behind)
    "payload_ahead_of_com_m": (-1.2, 0.0),
    # load, inflation (+-0.5 bar: ~+-10 %), wear and temperature (Pacejka, Tire and Vehicle Dynamics, ch. 1)
    "cornering_scale_front": (0.8, 1.2),
    "cornering_scale_rear": (0.8, 1.2),
    "grip_scale_front": (0.9, 1.0),
    "grip_scale_rear": (0.9, 1.0),
    # dry asphalt and concrete, peak (Wong, Theory of Ground Vehicles, table 1.1: 0.8-0.9 asphalt, up to 1.0)
    "road_friction": (0.7, 1.0),
    # up to Beaufort 4 ("moderate breeze", 5.5-7.9 m/s)
    "wind_mean_m_s": (0.0, 8.0),
    # gust std over the mean: near-ground turbulence intensity (IEC 61400-1 class B: ~0.2)
    "gust_intensity": (0.15, 0.25),
    "wind_from_rad": (-math.pi, math.pi),
    # the EPS's position-loop stiffness and column friction (the ranges the prototype varied)
    "eps_stiffness_scale": (0.8, 1.2),
    "eps_friction_scale": (0.5, 1.5),
}
PRESETS: dict[str, dict[str, tuple[float, float]]] = {
    "nominal": {},
    "everyday": EVERYDAY,
    # everyday's payload, wind direction and EPS, in everyday's order (the same Halton dimensions), and:
    "adverse": {**EVERYDAY,
                # worn tyres: less grip on a wet road, and their stiffness spread (Pacejka ch. 1)
                "cornering_scale_front": (0.7, 1.1), "cornering_scale_rear": (0.7, 1.1),
                "grip_scale_front": (0.8, 1.0), "grip_scale_rear": (0.8, 1.0),
                # wet asphalt (Wong, table 1.1: 0.5-0.7; a film of water to 0.4)
                "road_friction": (0.4, 0.7),
                # Beaufort 5-6 ("fresh" to "strong breeze")
                "wind_mean_m_s": (10.0, 15.0), "gust_intensity": (0.2, 0.3)},
}
"""Each preset's ranges, drawn uniformly and independently; a field left out keeps the nominal car's."""
assert tuple(PRESETS) == WORLD_PRESETS


@dataclass(frozen=True)
class PlantDraw:
    """One car on one road: what differs from `[vehicle]`/`[actuator]`'s car (scales are 1 for "as told")."""

    preset: str = "nominal"
    index: int = 0
    payload_kg: float = 0.0
    payload_ahead_of_com_m: float = 0.0
    cornering_scale_front: float = 1.0
    cornering_scale_rear: float = 1.0
    grip_scale_front: float = 1.0
    """The tyres' own peak friction, times the road's."""
    grip_scale_rear: float = 1.0
    road_friction: float = 1.0
    """The dry road's peak friction coefficient (with a tyre of `[vehicle] tyre_friction` 1.0)."""
    wet_from_m: float = -1.0
    """Distance along the path from which the road is wet (`[world]`'s, a scenario, not a draw)."""
    wet_friction: float = 0.6
    split_friction: float = -1.0
    """The dry road's friction left of the path (`[world]`'s, a scenario); negative: no split."""
    wind_mean_m_s: float = 0.0
    gust_intensity: float = 0.0
    wind_from_rad: float = 0.0
    """The direction the wind blows from (world frame, 0 = from +x)."""
    eps_stiffness_scale: float = 1.0
    eps_friction_scale: float = 1.0

    @property
    def is_nominal(self) -> bool:
        return all(getattr(self, f.name) == f.default for f in dataclasses.fields(self)
                   if f.name not in ("preset", "index"))

    def plant_config(self, cfg: SimConfig) -> SimConfig:
        """cfg with the plant's own tyres and EPS (the controllers keep cfg)."""
        if self.is_nominal:
            return cfg
        v, a = cfg.vehicle, cfg.actuator
        cfg = cfg.replace("vehicle", cornering_stiffness_front_n_rad=v.cornering_stiffness_front_n_rad
                          * self.cornering_scale_front,
                          cornering_stiffness_rear_n_rad=v.cornering_stiffness_rear_n_rad * self.cornering_scale_rear)
        return cfg.replace("actuator", eps_kp_nm_rad=a.eps_kp_nm_rad * self.eps_stiffness_scale,
                           eps_coulomb_friction_nm=a.eps_coulomb_friction_nm * self.eps_friction_scale)

    def road_friction_at(self, s_m: float, lateral_m: float = 0.0) -> float:
        """The road's peak friction at distance `s_m` along the path, `lateral_m` left of it."""
        if 0.0 <= self.wet_from_m <= s_m:
            return self.wet_friction
        return self.split_friction if self.split_friction >= 0.0 and lateral_m > 0.0 else self.road_friction

    def to_dict(self) -> dict[str, float | int | str]:
        return dataclasses.asdict(self)


def draw_plant(world: WorldParams) -> PlantDraw:
    """Plant `world.plant` of `world.preset` (the same for the same `world.seed`), with `world`'s wet part.

    Plant i is point i of a scrambled Halton sequence over the preset's ranges (scipy.stats.qmc): the first N
    plants cover the ranges evenly where N independent draws would leave holes, and the same index is the same
    point of the unit cube on every preset (everyday's plant 3 and adverse's are the same car, worse off)."""
    ranges = PRESETS[world.preset]
    values = {}
    if ranges:
        from scipy.stats import qmc
        sequence = qmc.Halton(d=len(ranges), scramble=True, seed=np.random.default_rng([world.seed, WORLD_STREAM]))
        sequence.fast_forward(world.plant)
        point = sequence.random(1)[0]
        values = {name: float(lo + u * (hi - lo)) for (name, (lo, hi)), u in zip(ranges.items(), point)}
    return PlantDraw(preset=world.preset, index=world.plant, wet_from_m=world.wet_from_m,
                     wet_friction=world.wet_friction, split_friction=world.split_friction, **values)


class Wind:
    """The wind on one run: a mean from the draw's direction plus Gauss-Markov gusts along it, as a side
    force and yaw moment on the car from the air's sideslip. `force_n(...)` once per control period."""

    def __init__(self, draw: PlantDraw, world_seed: int, run_seed: int, period_s: float) -> None:
        self.mean_m_s = draw.wind_mean_m_s
        self.gust_std_m_s = draw.gust_intensity * draw.wind_mean_m_s
        self.direction = (-math.cos(draw.wind_from_rad), -math.sin(draw.wind_from_rad))   # where the air goes
        self._keep = math.exp(-period_s / GUST_TIME_CONSTANT_S)
        self._rng = np.random.default_rng([world_seed, draw.index, run_seed, WIND_STREAM])
        self.gust_m_s = self.gust_std_m_s * float(self._rng.standard_normal())

    @property
    def active(self) -> bool:
        return self.mean_m_s > 0.0

    def advance(self) -> None:
        """The gust one control period on."""
        self.gust_m_s = (self._keep * self.gust_m_s
                         + self.gust_std_m_s * math.sqrt(1.0 - self._keep ** 2) * float(self._rng.standard_normal()))

    def side_force_n(self, car_velocity_m_s: tuple[float, float], heading_rad: float) -> float:
        """The side force on the car (N, + to its left) at its horizontal velocity (world frame) and heading:
        0.5 rho A dCy/dbeta |a| a_y, a the air's velocity relative to the car, a_y its sideways part."""
        speed = self.mean_m_s + self.gust_m_s
        ax = speed * self.direction[0] - car_velocity_m_s[0]
        ay = speed * self.direction[1] - car_velocity_m_s[1]
        lateral = -math.sin(heading_rad) * ax + math.cos(heading_rad) * ay
        return 0.5 * AIR_DENSITY_KG_M3 * FRONTAL_AREA_M2 * SIDE_FORCE_GRADIENT_1_RAD * math.hypot(ax, ay) * lateral
