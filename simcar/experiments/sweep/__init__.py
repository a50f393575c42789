"""`simcar sweep`: the comparison over every plant variant x speed x seed x track.

- `grid`: the sweep's axes, the plan of its tasks and cells (what runs, in which order);
- `backends`: where the tasks run, behind the `Backend` protocol: a local process pool, or
  `ray_backend` (Ray, imported only when asked for);
- `run`: the command itself (collect, train and tune per variant, then every cell; resumable);
- `report`: the aggregate table, sweep.md and the heat map.
"""
