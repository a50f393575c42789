"""The raycast car rides (struts on rays, tyres under load and at rest), measured from outside against
the rigid car of rounds 1-3 (`[vehicle] suspension = "rigid"`)."""
import pytest

from simcar.config import SimConfig
from simcar.experiments.ride import parked_steer, road_ride, roll_gradient_deg_per_g, standstill_kick

RAYCAST = SimConfig()
RIGID = SimConfig().replace("vehicle", suspension="rigid")


def test_the_raycast_car_is_the_default():
    assert RAYCAST.vehicle.suspension == "raycast"


@pytest.mark.parametrize("track", ["crest_road", "rfs_slope"])
def test_on_a_road_with_height_the_raycast_car_rides_smoothly_and_keeps_every_wheel_loaded(track):
    ride = road_ride(RAYCAST, track, 30.0)
    assert ride["status"] == "completed"
    assert ride["vertical_std_m_s2"] <= 0.3, ride
    assert ride["ticks_with_a_wheel_unloaded"] == 0 and ride["min_load_n"] > 1000.0, ride
    assert ride["front_load_std_over_mean"] < 0.15, ride


def test_the_rigid_cars_hop_on_the_crest_comes_from_the_physics_step():
    """Sphere wheels on the road mesh hop at 240 Hz with one Bullet step per physics step (vertical
    specific force std 1.2 m/s^2 measured, 7.2 at 80 Hz); integrated at the default 480 Hz they ride
    within 0.3 (measured 0.29), about the raycast car's figure."""
    coarse = RIGID.replace("control", physics_hz=240.0, solver_substeps=1)
    assert road_ride(coarse, "crest_road", 30.0)["vertical_std_m_s2"] > 0.8
    assert road_ride(RIGID, "crest_road", 30.0)["vertical_std_m_s2"] < 0.4


def test_roll_gradient_is_a_mid_size_sedans():
    """Passenger cars roll about 3-7 deg/g (Gillespie, Fundamentals of Vehicle Dynamics, ch. 8)."""
    assert 3.0 <= roll_gradient_deg_per_g(RAYCAST, 30.0) <= 7.0


def test_a_sideways_kick_at_a_standstill_dies_out_within_a_second():
    raycast, rigid = standstill_kick(RAYCAST), standstill_kick(RIGID)
    assert raycast["settle_s"] <= 1.0 and raycast["reversals"] <= 3, raycast
    assert rigid["settle_s"] > 2.0, rigid   # the undamped tyre spring of the rigid car rings on


def test_turning_the_wheels_while_parked_takes_the_scrub_torque():
    raycast, rigid = parked_steer(RAYCAST), parked_steer(RIGID)
    assert raycast["peak_demand_nm"] > 3.0 * rigid["peak_demand_nm"]
    assert raycast["final_angle_rad"] > 2.0   # the EPS still turns them
