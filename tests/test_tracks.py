"""Tracks: built-ins, the DLC formula, arcs, CSV loading, projection, malformed files."""
import math

import numpy as np
import pytest

from simcar.errors import SimcarError
from simcar.plant.track_segments import dlc_lateral_m
from simcar.plant.tracks import SPACING_M, builtin_names, load_track


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def csv_text(rows, with_z=True):
    head = "x,y,z,speed" if with_z else "x,y,speed"
    return head + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n"


def test_builtins_exist_and_load():
    assert {"dlc", "rfs_straight", "rfs_uturn", "rfs_slope"} <= set(builtin_names())
    for name in ("dlc", "rfs_straight", "rfs_uturn", "rfs_slope"):
        track = load_track(name)
        assert track.name == name
        assert track.length_m > 100
        assert np.all(track.speed_m_s > 0)
        assert np.all(np.isfinite(track.xyz))
        spacing = np.diff(track.s_m)
        assert spacing == pytest.approx(np.full_like(spacing, SPACING_M), rel=0.05)


def falcone_y(x):
    """The double-lane-change formula of Falcone et al. (2007), written out independently of simcar.plant.tracks."""
    z1 = 2.4 / 25 * (x - 27.19) - 1.2
    z2 = 2.4 / 21.95 * (x - 56.46) - 1.2
    return 4.05 / 2 * (1 + math.tanh(z1)) - 5.7 / 2 * (1 + math.tanh(z2))


DLC_X = [0.0, 20.0, 30.0, 39.69, 50.0, 55.0, 65.0, 80.0, 120.0, 199.0]


def test_dlc_formula_known_values():
    # x = 27.19 + 25/2: z1 = 0, so the first lane change is half done (2.025 m) while the second has
    # barely begun (2.85 (1 + tanh(-3.0336)) = 0.0132 m); the two changes net 4.05 - 5.7 m at the end
    assert dlc_lateral_m(39.69) == pytest.approx(2.025 - 0.0132, abs=2e-4)
    assert dlc_lateral_m(0.0) == pytest.approx(0.0, abs=0.01)
    assert dlc_lateral_m(200.0) == pytest.approx(4.05 - 5.7, abs=1e-6)
    xs = np.array(DLC_X)
    assert dlc_lateral_m(xs) == pytest.approx([falcone_y(x) for x in xs], abs=1e-12)


@pytest.mark.parametrize("x", DLC_X)
def test_dlc_reference_path_matches_the_formula(x):
    track = load_track("dlc")
    assert np.all(np.diff(track.xyz[:, 0]) > 0)
    assert track.xyz[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert track.xyz[-1, 0] == pytest.approx(200.0, abs=0.05)
    y = np.interp(x, track.xyz[:, 0], track.xyz[:, 1])
    assert y == pytest.approx(falcone_y(x), abs=2e-3)


def test_dlc_is_entered_at_30_kmh_and_has_cones():
    track = load_track("dlc")
    assert track.speed_at(0.0) == pytest.approx(30 / 3.6)
    assert np.allclose(track.speed_m_s, 30 / 3.6)
    assert len(track.cones_xy) > 10


@pytest.mark.parametrize("angle_deg, transition_m", [(90.0, 0.0), (-90.0, 0.0), (180.0, 12.0), (45.0, 5.0)])
def test_arcs_turn_by_their_angle(tmp_path, angle_deg, transition_m):
    path = write(tmp_path, "arc.toml", f"""
[track]
name = "arc"
[[segment]]
kind = "straight"
length_m = 20.0
[[segment]]
kind = "arc"
radius_m = 20.0
angle_deg = {angle_deg}
transition_m = {transition_m}
[[segment]]
kind = "straight"
length_m = 20.0
""")
    track = load_track(path)
    turned = track.heading_rad[-1] - track.heading_rad[0]
    assert math.degrees(turned) == pytest.approx(angle_deg, abs=0.5)
    # the constant part of the arc has curvature 1/R, with the sign of the turn
    mid = track.index_at(20.0 + abs(math.radians(angle_deg)) * 20.0 / 2 + transition_m / 2)
    assert track.curvature_1_m[mid] == pytest.approx(math.copysign(1 / 20.0, angle_deg), rel=0.03)


def test_uturn_turns_round_and_comes_back():
    track = load_track("rfs_uturn")
    assert track.heading_rad[-1] - track.heading_rad[0] == pytest.approx(math.pi, abs=0.01)
    assert track.xyz[-1, 0] == pytest.approx(track.xyz[0, 0], abs=0.5)
    # the return leg lies left: two radii, plus what the clothoid eases add
    assert 24.0 < track.xyz[-1, 1] < 26.0
    # 25 km/h on the straights, slowed to the 2.5 m/s^2 lateral limit in the 12 m turn
    assert track.speed_m_s.max() == pytest.approx(25 / 3.6)
    assert track.speed_m_s.min() == pytest.approx(math.sqrt(2.5 * 12.0), rel=0.01)


def test_slope_climbs_and_descends():
    track = load_track("rfs_slope")
    z = track.xyz[:, 2]
    assert z.max() > 3.5                 # 70 m at 6 %: about 4.2 m
    assert z[0] == pytest.approx(0.0, abs=0.01) and z[-1] == pytest.approx(0.0, abs=0.05)
    assert track.grade.max() == pytest.approx(0.06, abs=0.005)
    assert track.grade.min() == pytest.approx(-0.06, abs=0.005)


@pytest.mark.parametrize("with_z", [True, False])
def test_csv_track_loads_with_and_without_z(tmp_path, with_z):
    rows = [(float(i), 0.0, 0.05 * i, 8.0) if with_z else (float(i), 0.0, 8.0) for i in range(0, 51, 5)]
    track = load_track(write(tmp_path, "road.csv", csv_text(rows, with_z)))
    assert track.name == "road"
    assert track.length_m == pytest.approx(50.0)
    assert np.allclose(track.speed_m_s, 8.0)
    assert np.allclose(track.xyz[:, 1], 0.0)
    assert track.xyz[-1, 2] == pytest.approx(2.5 if with_z else 0.0)
    assert np.allclose(track.heading_rad, 0.0)


def test_csv_curve_keeps_its_shape(tmp_path):
    a = np.linspace(0, math.pi / 2, 40)
    rows = [(30 * math.sin(t), 30 * (1 - math.cos(t)), 0.0, 5.0) for t in a]
    track = load_track(write(tmp_path, "bend.csv", csv_text(rows)))
    assert track.length_m == pytest.approx(30 * math.pi / 2, rel=2e-3)
    assert track.heading_rad[-1] == pytest.approx(math.pi / 2, abs=0.05)


def test_project_gives_signed_lateral_error_left_positive():
    track = load_track("rfs_straight")
    s, e, h = track.project(50.0, 1.2)
    assert s == pytest.approx(50.0, abs=1e-6) and e == pytest.approx(1.2) and h == pytest.approx(0.0)
    s, e, _ = track.project(80.0, -0.7, s_hint_m=75.0)
    assert s == pytest.approx(80.0, abs=1e-6) and e == pytest.approx(-0.7)


def test_project_with_a_hint_stays_on_its_leg_of_the_uturn():
    track = load_track("rfs_uturn")
    # a point half way between the two legs: with a hint on the return leg it projects there
    far = track.length_m - 40.0
    p = track.point_at(far)
    s, e, h = track.project(p[0], p[1] + 0.5, s_hint_m=far)
    assert s == pytest.approx(far, abs=0.1)
    assert e == pytest.approx(-0.5, abs=1e-3)   # heading -x: +y is to the car's right
    assert abs(abs(h) - math.pi) < 0.01


BAD_CSV = {
    "too_few_points": csv_text([(0, 0, 0, 5), (10, 0, 0, 5)]),
    "duplicate_points": csv_text([(0, 0, 0, 5), (10, 0, 0, 5), (10, 0, 0, 5), (20, 0, 0, 5)]),
    "self_crossing": csv_text([(0, 0, 0, 5), (20, 0, 0, 5), (20, 10, 0, 5), (10, 10, 0, 5), (10, -10, 0, 5)]),
    "nan_coordinate": csv_text([(0, 0, 0, 5), (10, "nan", 0, 5), (20, 0, 0, 5)]),
    "zero_speed": csv_text([(0, 0, 0, 0), (10, 0, 0, 0), (20, 0, 0, 0)]),
    "negative_speed": csv_text([(0, 0, 0, 5), (10, 0, 0, -1), (20, 0, 0, 5)]),
    "not_a_number": csv_text([(0, 0, 0, 5), (10, "ten", 0, 5), (20, 0, 0, 5)]),
    "bad_header": "a,b,c\n1,2,3\n4,5,6\n7,8,9\n",
    "empty": "",
}
BAD_CSV_WORDS = {"too_few_points": "at least 3", "duplicate_points": "same", "self_crossing": "crosses itself",
                 "nan_coordinate": "NaN", "zero_speed": "positive", "negative_speed": "positive",
                 "not_a_number": "not a number", "bad_header": "header", "empty": "header"}


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_malformed_csv_is_a_simcar_error(tmp_path, case):
    with pytest.raises(SimcarError, match=BAD_CSV_WORDS[case]):
        load_track(write(tmp_path, f"{case}.csv", BAD_CSV[case]))


BAD_TOML = {
    "syntax": ("[track\nname = 'x'\n", "not valid TOML"),
    "no_segments": ("[track]\nname = 'x'\n", "no \\[\\[segment\\]\\]"),
    "unknown_kind": ("[[segment]]\nkind = 'spiral'\nlength_m = 5.0\n", "unknown kind"),
    "negative_length": ("[[segment]]\nkind = 'straight'\nlength_m = -5.0\n", "positive number length_m"),
    "nan_length": ("[[segment]]\nkind = 'straight'\nlength_m = nan\n", "positive number length_m"),
    "zero_speed": ("[track]\nspeed_kmh = 0.0\n[[segment]]\nkind = 'straight'\nlength_m = 50.0\n", "speed"),
    "zero_angle_arc": ("[[segment]]\nkind = 'arc'\nradius_m = 10.0\nangle_deg = 0.0\n", "non-zero angle"),
    "transition_too_long": ("[[segment]]\nkind = 'arc'\nradius_m = 10.0\nangle_deg = 10.0\ntransition_m = 5.0\n",
                            "transition_m"),
    "self_crossing": ("[[segment]]\nkind = 'straight'\nlength_m = 30.0\n"
                      "[[segment]]\nkind = 'arc'\nradius_m = 5.0\nangle_deg = 270.0\n"
                      "[[segment]]\nkind = 'straight'\nlength_m = 30.0\n", "crosses itself"),
    "narrow_road": ("[track]\nroad_width_m = 1.0\n[[segment]]\nkind = 'straight'\nlength_m = 50.0\n",
                    "road_width_m"),
    "steep_crossfall": ("[track]\ncrossfall = 0.3\n[[segment]]\nkind = 'straight'\nlength_m = 50.0\n",
                        "crossfall must be a number from -0.1 to 0.1"),
    "crowned_not_bool": ("[track]\ncrowned = 1\n[[segment]]\nkind = 'straight'\nlength_m = 50.0\n",
                         "crowned must be true or false"),
}


@pytest.mark.parametrize("case", sorted(BAD_TOML))
def test_malformed_toml_track_is_a_simcar_error(tmp_path, case):
    text, words = BAD_TOML[case]
    with pytest.raises(SimcarError, match=words):
        load_track(write(tmp_path, f"{case}.toml", text))


def test_unknown_track_and_missing_file_and_wrong_suffix(tmp_path):
    with pytest.raises(SimcarError, match="unknown track 'moon'.*dlc"):
        load_track("moon")
    with pytest.raises(SimcarError, match="does not exist"):
        load_track(tmp_path / "nope.csv")
    with pytest.raises(SimcarError, match=r"\.toml or \.csv"):
        load_track(write(tmp_path, "road.txt", "x,y,speed\n"))


def _held_steering_on(tmp_path, crossfall: float) -> float:
    """The mean steering-wheel angle the baseline tracker holds over the second half of a straight 80 m
    road banked by `crossfall`, exact sensors and ideal actuator."""
    from simcar.config import SimConfig
    from simcar.sim import simulate
    track = load_track(write(tmp_path, "bank.toml", f"[track]\ncrossfall = {crossfall}\n"
                                                     "[[segment]]\nkind = 'straight'\nlength_m = 80.0\n"))
    run = simulate(track, SimConfig().replace("sensors", preset="ideal").replace("actuator", ideal=True))
    assert run.status == "completed"
    s, swa = np.asarray(run.columns["s"]), np.asarray(run.columns["steering_wheel_angle"])
    return float(swa[s > 40.0].mean())


def test_a_banked_road_pulls_the_car_down_its_slope_and_the_tracker_steers_up_it(tmp_path):
    """Banked 5 % falling to the right, gravity pulls the car right (0.49 m/s^2): the tracker holds the path by
    steering left (+); the mirror road the other way by as much; a flat road needs no steering."""
    left, right = _held_steering_on(tmp_path, 0.05), _held_steering_on(tmp_path, -0.05)
    assert left > 0.01 and right == pytest.approx(-left, rel=0.05)
    crowned = load_track(write(tmp_path, "crown.toml", "[track]\ncrossfall = 0.03\ncrowned = true\n"
                                                       "[[segment]]\nkind = 'straight'\nlength_m = 50.0\n"))
    assert crowned.surface_rise_m(-2.0) == crowned.surface_rise_m(2.0) == pytest.approx(-0.06)
    assert crowned.fingerprint != load_track(write(tmp_path, "flat.toml", "[[segment]]\nkind = 'straight'\n"
                                                                          "length_m = 50.0\n")).fingerprint
