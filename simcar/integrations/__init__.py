"""Integrations with the field's tools: MCAP/Foxglove export, a Gymnasium environment,
plug-in compensators, the Ray sweep backend and ROS bag import.

Each imports its optional dependency lazily and names the extra to install when it is
missing. May import every layer below (plant, control, learn, sim, render); the
experiments and the CLI import it, never the other way round.
"""
