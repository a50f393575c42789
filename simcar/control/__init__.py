"""The control stack at 20 Hz, pure Python/NumPy (no PyBullet, no torch).

The path tracker (planning layer), drive-by-wire steering and speed control,
the paper's eq. (5) feedforward stage, the compensators that can sit
between the nominal command and the actuator, and the guards that decide how
much say a learned term gets (authority). Imports the shared modules and
`simcar.plant` (for the track geometry) only.
"""
