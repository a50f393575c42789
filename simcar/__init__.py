"""simcar: a delayed steering actuator, a learned feedforward compensator, and a
PyBullet car to show what one does to the other (Wang et al., paper.md)."""

__version__ = "0.1.0"
