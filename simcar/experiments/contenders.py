"""A comparison's runs, built and driven: each run of simcar.output.run_registry (its tracker, actuator,
compensator and the choices it makes) turned into a config and a compensator once, then driven on every
plant and seed as one task each (`run_plants`; `run_seeds` on one plant).

`ComparisonSpec` is everything a comparison drives besides the track and config (the runs, the models, the
plug-ins, the speed): frozen, so that each worker process builds the same contenders once from it and a run
depends on its config, plant and seed only. Where a model folder is not given, the committed one is used;
a run whose model is missing is left out (`resolved`).
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

from simcar.config import SimConfig
from simcar.errors import SimcarError
from simcar.output.run_registry import RUN_SPECS
from simcar.output.run_styles import RUN_LABELS
from simcar.plant.tracks import Track

RUNS = tuple(name for name, spec in RUN_SPECS.items() if spec.in_compare)
"""compare's runs, in its order (the registry's)."""
PLUGIN = "plugin"
"""The run of a user's plug-in compensator (`--compensator`), beside the references."""
TRACKER_PLUGIN = "tracker_plugin"
"""The run of a user's plug-in tracker (`--tracker`): delayed actuator, no compensation, like `retuned`."""
PLUGINS = (PLUGIN, TRACKER_PLUGIN)
_NEEDS_RESIDUAL = tuple(n for n, s in RUN_SPECS.items()
                        if s.mpc_residual or s.compensator == "model_based_learned_actuator")


@dataclass(frozen=True)
class ComparisonSpec:
    """What a comparison drives besides the track and the config: its `runs` (names of RUN_SPECS), the
    learned compensator's model (`model_dir`), the MPC's learned compensator (`mpc_model_dir`; None: the
    committed models/tdnn_mpc, else `model_dir`), the actuator residual of the `*_learned_actuator` runs
    (`residual_model_dir`; None: the committed models/actuator_residual), the linear ARX of `learned_arx`
    (`arx_model_dir`; None: models/arx), the paper-faithful model of `learned_paper` (`paper_model_dir`;
    None: models/tdnn_paper); eq. (5)'s gains on the MPC (`mpc_gains`; None: the gain rule's stored choice
    where it was made for that model, else `[compensator]`'s), the retuned tracker (`retuned`; None: the
    stored table, else the rule now). `check_model` compares each model's training actuator with the run's
    (a warning, an error with `strict`); `plugin` (`module:Class` or `file.py:Class`) adds a delayed run with
    that compensator (PLUGIN), `tracker` a delayed, uncompensated run with that plug-in tracker
    (TRACKER_PLUGIN). Speeds: the track's profile, or `speed_override_m_s`, times `speed_scale`."""

    model_dir: str
    runs: tuple[str, ...] = RUNS
    speed_override_m_s: float | None = None
    speed_scale: float = 1.0
    strict: bool = False
    check_model: bool = True
    plugin: str | None = None
    tracker: str | None = None
    mpc_model_dir: str | None = None
    residual_model_dir: str | None = None
    arx_model_dir: str | None = None
    paper_model_dir: str | None = None
    mpc_gains: tuple[tuple[str, float], ...] | None = None
    retuned: tuple[tuple[str, float], ...] | None = field(default=None)

    def __post_init__(self) -> None:
        unknown = [r for r in self.runs if r not in RUN_SPECS or r in PLUGINS]
        if unknown:
            raise ValueError(f"unknown comparison runs {unknown}")
        for name in ("model_dir", "mpc_model_dir", "residual_model_dir", "arx_model_dir", "paper_model_dir"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, str):
                object.__setattr__(self, name, str(value))
        for name in ("mpc_gains", "retuned"):
            value = getattr(self, name)
            if isinstance(value, dict):
                object.__setattr__(self, name, tuple(sorted(value.items())))

    def resolved(self) -> "ComparisonSpec":
        """Every model folder named (the committed ones where None), runs whose model is missing left out."""
        from simcar.resources import arx_model_dir, mpc_model_dir, paper_model_dir, residual_model_dir

        def committed(path: Path) -> str | None:
            return str(path) if (path / "model.json").exists() else None

        mpc = self.mpc_model_dir or committed(mpc_model_dir()) or self.model_dir
        residual = self.residual_model_dir or committed(residual_model_dir())
        arx = self.arx_model_dir or str(arx_model_dir())
        paper = self.paper_model_dir or str(paper_model_dir())
        runs = tuple(r for r in self.runs if not (r == "learned_arx" and not (Path(arx) / "model.json").exists())
                     and not (residual is None and r in _NEEDS_RESIDUAL))
        return replace(self, runs=runs, mpc_model_dir=mpc, residual_model_dir=residual, arx_model_dir=arx,
                       paper_model_dir=paper)


@dataclass
class Contender:
    """One run of a comparison, built once and driven at every seed: its config (at the comparison's seed;
    each seed replaces `[run] seed`), compensator (reset by the loop at each run's start) or None, tracker
    factory or None (the config's tracker) and label."""

    name: str
    cfg: SimConfig
    compensator: Any
    tracker_factory: Any
    label: str


def resolve_retuned(cfg: SimConfig, workers: int = 2) -> dict[str, float]:
    """The tracker retuned for cfg's actuator: from the stored table, else by running the rule now."""
    from simcar.experiments.tuning import choose_tracker, retuned_tracker_params
    params = retuned_tracker_params(cfg)
    if params is None:
        print(f"simcar: no stored retuned tracker for dead time {cfg.actuator.dead_time_s:g} s on this plant; "
              "running the tracker rule on the RFS tracks now (about 12 minutes on 2 cores; tools/tune_tracker.py stores it)", file=sys.stderr, flush=True)
        params = choose_tracker(cfg, workers)["params"]
    return params


def reference_configs(cfg: SimConfig) -> tuple[SimConfig, SimConfig, SimConfig]:
    """(ideal actuator, MPC, MPC on the ideal actuator) configs of a comparison, the MPC's at the tracker
    rule's stored weights (read once per comparison)."""
    from simcar.experiments.tuning import MPC_FILE, mpc_weights, table_miss
    ideal = cfg.replace("actuator", ideal=True)
    mpc = cfg.replace("control", tracker="mpc")
    mpc_ideal = mpc.replace("actuator", ideal=True)
    weights, weights_ideal = mpc_weights(mpc), mpc_weights(mpc_ideal)
    if weights is None:
        _warn_once(f"simcar: the tracker rule has no stored MPC weights for this car, actuator and sensors "
                   f"({table_miss(MPC_FILE, mpc)}; tools/tune_mpc.py stores them); the MPC runs at [mpc]'s own weights")
    return (ideal, mpc.replace("mpc", **(weights or {})), mpc_ideal.replace("mpc", **(weights_ideal or {})))


_WARNED: set[str] = set()


def _warn_once(text: str) -> None:
    if text not in _WARNED:
        _WARNED.add(text)
        print(text, file=sys.stderr)


@dataclass(frozen=True)
class _Shared:
    """What the runs of one comparison share, worked out once: the reference configs, the retuned tracker's
    parameters and eq. (5)'s gains on the MPC."""

    ideal: SimConfig
    mpc: SimConfig
    mpc_ideal: SimConfig
    retuned: dict[str, float] | None
    mpc_gains: dict[str, float]


def _shared(cfg: SimConfig, spec: ComparisonSpec) -> _Shared:
    from simcar.experiments.tuning import mpc_compensator_gains
    ideal, mpc, mpc_ideal = reference_configs(cfg)
    retuned = dict(spec.retuned) if spec.retuned is not None else None
    if retuned is None and any(RUN_SPECS[r].tracker == "retuned" for r in spec.runs):
        retuned = resolve_retuned(cfg)
    gains = dict(spec.mpc_gains) if spec.mpc_gains is not None else (
        mpc_compensator_gains(cfg.replace("control", tracker="mpc"), spec.mpc_model_dir) or {})
    return _Shared(ideal, mpc, mpc_ideal, retuned, {k: v for k, v in gains.items() if k in ("kp", "ki", "kd")})


def run_config(name: str, cfg: SimConfig, spec: ComparisonSpec, shared: _Shared | None = None) -> SimConfig:
    """The config run `name` of RUN_SPECS drives, from the comparison's cfg; `shared`: _shared(cfg, spec) of
    the resolved spec, worked out here when not given."""
    from simcar.experiments.tuning import stored_residual_gain
    run = RUN_SPECS[name]
    if shared is None:
        spec = spec.resolved()
        shared = _shared(cfg, spec)
    if run.tracker == "mpc":
        out = shared.mpc_ideal if run.actuator == "ideal" else shared.mpc
    else:
        out = {"delayed": cfg, "ideal": shared.ideal,
               "no_dead_time": cfg.replace("actuator", dead_time_s=0.0)}[run.actuator]
    if run.tracker == "retuned":
        out = out.replace("control", **shared.retuned)
    residual = spec.residual_model_dir

    def residual_gain(pairing: str) -> float:   # the gain rule's choice for this residual, else [mpc]'s
        gain = stored_residual_gain(out, pairing, residual)
        return out.mpc.actuator_residual_gain if gain is None else gain

    if run.mpc_residual:
        out = out.replace("mpc", actuator_residual_model=residual, actuator_residual_gain=residual_gain("mpc"))
    if run.compensator == "model_based_learned_actuator":
        out = out.replace("mpc", actuator_residual_gain=residual_gain("model_based"))
    if run.mpc_adapting:
        out = out.replace("mpc", adapt_online=True).replace("sensors", estimate_side_force=True)
    if run.mpc_gains:
        out = out.replace("compensator", **shared.mpc_gains)
    return out


def _compensator(name: str, track: Track, cfg: SimConfig, run_cfg: SimConfig, spec: ComparisonSpec,
                 shared: _Shared):
    """Run `name`'s compensator (None without one), its model loaded and checked now."""
    from simcar.control.compensators import ModelBasedCompensator
    from simcar.control.lateral_model import ActuatorModel, dead_time_ticks
    from simcar.control.learned_model import build_learned
    from simcar.control.mpc import told_actuator
    from simcar.experiments.tuning import model_based_with_residual
    run = RUN_SPECS[name]
    kind, speed = run.compensator, (spec.speed_override_m_s, spec.speed_scale)
    if kind is None:
        return None
    learned = {"learned": (spec.model_dir, cfg), "learned_arx": (spec.arx_model_dir, cfg),
               "learned_paper": (spec.paper_model_dir, cfg),
               "learned_mpc": (spec.mpc_model_dir, cfg.replace("control", tracker="mpc")
                               .replace("compensator", **shared.mpc_gains))}
    if kind in learned:
        model_dir, model_cfg = learned[kind]
        return build_learned(model_dir, model_cfg, spec.strict, spec.check_model, adaptive=run.adaptive)
    if kind == "model_based_dead_time":
        told = ActuatorModel(dead_time_ticks(cfg.actuator.dead_time_s, cfg.control.control_period_s))
        return ModelBasedCompensator(track, cfg, told, name, *speed)
    if kind == "model_based":
        return ModelBasedCompensator(track, cfg, told_actuator(cfg), name, *speed)
    if kind == "model_based_learned_actuator":
        return model_based_with_residual(track, run_cfg, spec.residual_model_dir, *speed)
    raise ValueError(f"run {name}: no builder for compensator {kind!r}")


def build_contenders(track: Track, cfg: SimConfig, spec: ComparisonSpec) -> list[Contender]:
    """The comparison's runs (spec's, in its order), each model and plug-in loaded once; a missing or
    unfit model fails here, before any run."""
    spec = spec.resolved()
    shared = _shared(cfg, spec)
    out = []
    for name in spec.runs:
        run_cfg = run_config(name, cfg, spec, shared)
        out.append(Contender(name, run_cfg, _compensator(name, track, cfg, run_cfg, spec, shared), None,
                             RUN_LABELS[name]))
    if spec.plugin is not None:
        from simcar.integrations.plugins import build_compensator
        user = build_compensator(spec.plugin, cfg, track)
        out.append(Contender(PLUGIN, cfg, user, None, f"delayed + {user.name} (plug-in)"))
    if spec.tracker is not None:
        from simcar.integrations.plugins import tracker_factory
        out.append(Contender(TRACKER_PLUGIN, cfg, None, tracker_factory(spec.tracker, cfg),
                             f"delayed, tracker {spec.tracker.rpartition(':')[2]} (plug-in)"))
    return out


def run_contenders(track: Track, contenders: list[Contender], seed: int, speed_override_m_s: float | None = None,
                   speed_scale: float = 1.0, sim_options: dict[str, Any] | None = None, view=None,
                   plant: int | None = None) -> dict[str, Any]:
    """Every contender at noise seed `seed` (on `[world]` draw `plant`, None: the contenders' own); returns
    {name: RunResult}. `sim_options` go to every `simulate`; with a live GUI (`view`, a
    simcar.integrations.gui.LiveView) each run is drawn in its own colour and name."""
    from simcar.sim import simulate
    results = {}
    for c in contenders:
        comp = c.compensator
        run_cfg = c.cfg.replace("run", seed=seed)
        if plant is not None:
            run_cfg = run_cfg.replace("world", plant=plant)
        if RUN_SPECS[c.name].reidentified:
            run_cfg = run_cfg.replace("mpc", **_reidentified(run_cfg))
        result = simulate(track, run_cfg, speed_override_m_s=speed_override_m_s,
                          speed_scale=speed_scale, compensator=comp, label=c.label,
                          extra_meta={"compare_run": c.name}, tracker_factory=c.tracker_factory,
                          **(view.options(c.name, c.label) if view is not None else (sim_options or {})))
        if comp is not None:
            result.metrics["compensator_faults"] = comp.faults
            result.meta["metrics"] = result.metrics
        if c.name == PLUGIN:
            result.meta["compensator_fault"] = comp.fault_summary()
        results[c.name] = result
    return results


def run_comparison(track: Track, cfg: SimConfig, spec: ComparisonSpec,
                   sim_options: dict[str, Any] | None = None) -> dict[str, Any]:
    """One comparison at cfg's seed, in this process; returns {name: RunResult}."""
    contenders = build_contenders(track, cfg, spec)
    return run_contenders(track, contenders, cfg.run.seed, spec.speed_override_m_s, spec.speed_scale, sim_options)


def run_seeds(track: Track, cfg: SimConfig, spec: ComparisonSpec, seeds: list[int], workers: int = 1,
              sim_options: dict[str, Any] | None = None) -> dict[int, dict[str, Any]]:
    """The comparison at each noise seed on cfg's plant (`[world] plant`); {seed: {name: RunResult}}
    (run_plants with that one plant)."""
    plant = cfg.world.plant
    return run_plants(track, cfg, spec, [plant], seeds, workers, sim_options=sim_options)[plant]


def run_plants(track: Track, cfg: SimConfig, spec: ComparisonSpec, plants: list[int], seeds: list[int],
               workers: int = 1, backend: str = "local", progress: bool = False,
               sim_options: dict[str, Any] | None = None, done: dict[tuple[int, int, str], Any] | None = None,
               on_result: Callable[[int, int, str, Any], None] | None = None) -> dict[int, dict[int, dict[str, Any]]]:
    """Every contender on each plant of cfg's `[world] preset` (its draw `plant`) at each noise seed;
    {plant: {seed: {name: RunResult}}}. Each (plant, seed, contender) is one task of the backend ("local":
    a process pool of `workers`, in this process with 1; "ray"); the contenders are built (models loaded)
    once per process. The same results whatever the backend, worker count or order: a run depends on its
    config, plant and seed only. `done` holds runs finished earlier, keyed (plant, seed, name), which are
    not driven again (a resumed comparison); `on_result(plant, seed, name, result)` is called in this
    process as each new run finishes (to write its log at once)."""
    from tqdm import tqdm
    from simcar.runtime.backends import make_backend
    contenders = build_contenders(track, cfg, spec)   # here too: a bad model fails before any work
    quiet = replace(spec, check_model=False)           # the workers' copies: warned once, here
    _worker_contenders[_key(track, cfg, quiet)] = {c.name: c for c in contenders}
    names = [c.name for c in contenders]
    out: dict[int, dict[int, dict[str, Any]]] = {plant: {seed: {} for seed in seeds} for plant in plants}
    for (plant, seed, name), result in (done or {}).items():
        if plant in out and seed in out[plant] and name in names:
            out[plant][seed][name] = result
    items = [((track, cfg, quiet), plant, seed, name, sim_options) for plant in plants for seed in seeds
             for name in names if name not in out[plant][seed]]
    if not items:
        return {plant: {seed: {name: out[plant][seed][name] for name in names} for seed in seeds} for plant in plants}
    pool = make_backend(backend, min(workers, len(items)))
    try:
        with tqdm(total=len(items), desc="compare", unit="run", disable=not progress, file=sys.stderr) as bar:
            for i, result in pool.run(_one_run, items):
                if isinstance(result, BaseException):
                    raise SimcarError(f"a comparison run could not finish ({type(result).__name__}: {result})")
                _, plant, seed, name, _ = items[i]
                out[plant][seed][name] = result
                if on_result is not None:
                    on_result(plant, seed, name, result)
                bar.update()
    finally:
        pool.close()
    return {plant: {seed: {name: out[plant][seed][name] for name in names} for seed in seeds} for plant in plants}


_reidentified_by_plant: dict[tuple, dict[str, float]] = {}
"""A process's re-identified `[mpc]` values per plant (its world, draw, sensors and actuator), made once."""


def _reidentified(cfg: SimConfig) -> dict[str, float]:
    from simcar.experiments.identify import reidentified_mpc
    key = (cfg.world, cfg.sensors, cfg.actuator, cfg.vehicle)
    if key not in _reidentified_by_plant:
        _reidentified_by_plant[key] = reidentified_mpc(cfg)
    return _reidentified_by_plant[key]


_worker_contenders: dict[tuple, dict[str, Contender]] = {}
"""A process's contenders by name, per comparison (its track, config and spec), built once."""


def _key(track: Track, cfg: SimConfig, spec: ComparisonSpec) -> tuple:
    return track.fingerprint, cfg, spec


def _one_run(item: tuple):
    """One contender on one plant at one seed (a backend task): its RunResult."""
    (track, cfg, spec), plant, seed, name, sim_options = item
    key = _key(track, cfg, spec)
    if key not in _worker_contenders:
        _worker_contenders[key] = {c.name: c for c in build_contenders(track, cfg, spec)}
    c = _worker_contenders[key][name]
    return run_contenders(track, [c], seed, spec.speed_override_m_s, spec.speed_scale, sim_options=sim_options,
                          plant=plant)[name]
