"""simcar: a delayed steering actuator, a learned feedforward compensator, and a
PyBullet car to show what one does to the other (Wang et al.; what the package
reproduces of their paper is in the README and docs/design.md)."""

__version__ = "0.1.0"
