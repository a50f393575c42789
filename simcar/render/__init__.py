"""Rendering: the replay scene rebuilt from a log, cameras, the HUD, the H.264
writer, and `simcar render`. Replays logged poses; never runs the physics.

Imports the shared modules and `simcar.plant` (track geometry, road meshes).
"""
