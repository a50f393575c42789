"""`simcar sweep`: the comparison over every plant variant x speed x seed x track.

- `grid`: the sweep's axes, the plan of its tasks and cells (what runs, in which order);
- where the tasks run: simcar.runtime.backends (a local process pool, or Ray);
- `run`: the command itself (collect, train and tune per variant, then every cell; resumable);
- `report`: the aggregate table, sweep.md and the heat map.
"""
