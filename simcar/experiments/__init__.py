"""What the commands run: collect, drive, compare, sweep, demo, the tuning
rules and the report. The top of the house: may import every layer below
(plant, control, learn, render, sim); nothing below imports it.
"""
