"""How a run ends (`simcar.sim.end_status`): each rule at its named threshold, the stall clock."""
from simcar.config import RunParams
from simcar.sim import FINISH_MARGIN_M, STALL_GRACE_S, STALL_SPEED_M_S, end_status

RUN = RunParams()
LENGTH_M = 100.0


def _row(t=5.0, s=50.0, speed=8.0, lateral_error=0.0):
    return {"t": t, "s": s, "speed": speed, "lateral_error": lateral_error}


def test_each_rule_at_its_threshold():
    assert end_status(_row(s=LENGTH_M - FINISH_MARGIN_M), 0, 0, LENGTH_M, RUN, None)[0] == "completed"
    assert end_status(_row(s=LENGTH_M - FINISH_MARGIN_M - 0.01), 0, 0, LENGTH_M, RUN, None)[0] is None
    edge = RUN.max_lateral_error_m
    assert end_status(_row(lateral_error=-edge * 1.001), 0, 0, LENGTH_M, RUN, None)[0] == "off_road"
    assert end_status(_row(lateral_error=edge), 0, 0, LENGTH_M, RUN, None)[0] is None
    tilt = RUN.max_roll_pitch_rad * 1.001
    assert end_status(_row(), 0, tilt, LENGTH_M, RUN, None)[0] == "rolled_over"
    assert end_status(_row(), -tilt, 0, LENGTH_M, RUN, None)[0] == "rolled_over"


def test_the_stall_clock_starts_below_the_speed_after_the_grace_and_resets_when_moving():
    slow = STALL_SPEED_M_S * 0.9
    assert end_status(_row(t=STALL_GRACE_S * 0.9, speed=slow), 0, 0, LENGTH_M, RUN, None) == (None, None)
    t0 = STALL_GRACE_S + 0.5
    status, since = end_status(_row(t=t0, speed=slow), 0, 0, LENGTH_M, RUN, None)
    assert (status, since) == (None, t0)
    assert end_status(_row(t=t0 + RUN.stall_time_s, speed=slow), 0, 0, LENGTH_M, RUN, since)[0] is None
    assert end_status(_row(t=t0 + RUN.stall_time_s + 0.05, speed=slow), 0, 0, LENGTH_M, RUN, since)[0] == "stalled"
    assert end_status(_row(t=t0 + 1.0, speed=STALL_SPEED_M_S), 0, 0, LENGTH_M, RUN, since) == (None, None)
