"""The plant: everything the controller drives and cannot change.

Tracks (the reference path and road), the PyBullet road and car, the delayed
steering actuator, and what-if faults that wrap the actuator. Imports only the
shared top-level modules (config, errors, logs, metrics, resources).
"""
