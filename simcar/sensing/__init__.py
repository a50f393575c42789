"""Sensing: the plant's truth in, what a car's sensors and state estimator report out.

`sensors` models the GNSS/INS pose, the IMU, the wheel speeds and the steering-angle sensor of a
research MKZ (noise, per-run bias, drift, update rate, latency), each preset sourced; `estimator`
is the Kalman filter that the controllers read instead of raw sensors. Pure NumPy, no PyBullet.
Imports the shared top-level modules and `simcar.plant.interface` (the true state's type) only;
the controllers import this layer, never the plant's state.
"""
