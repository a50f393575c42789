"""A trained model on disk: a directory with `weights.safetensors` and `model.json`.

model.json holds the architecture, features, taps, horizon, sample period,
normalisation, seeds, a fingerprint of the training logs, metrics, the simcar
version, the actuator and tracker config the logs were driven with (`trained_on`)
and the SHA-256 of the weights file. Loading validates all of it
(format version, shapes, finite values, the weights hash) and refuses anything
else with a one-line SimcarError. Saving writes a temporary directory and
renames it, and never replaces an existing directory unless asked to. NumPy only.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from safetensors.numpy import load as load_safetensors
from safetensors.numpy import save as save_safetensors

from simcar import __version__
from simcar.config import toml_value
from simcar.output.json_format import dumps
from simcar.errors import SimcarError
from simcar.learn.nn.data import FEATURE_COLUMNS, Normalisation
from simcar.learn.nn.spec import ARCHS, NetSpec

FORMAT_VERSION = 1
WEIGHTS_FILE = "weights.safetensors"
META_FILE = "model.json"


@dataclass
class ModelArtifact:
    """Everything needed to predict e(t + horizon) with an ensemble, and where it came from."""

    spec: NetSpec
    features: tuple[str, ...]
    horizon_ticks: int
    sample_period_s: float
    normalisation: Normalisation
    params: dict[str, np.ndarray]
    """Each (E, *member_shape), float64."""
    seeds: list[int]
    training: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    trained_on: dict[str, Any] = field(default_factory=dict)
    """{"actuator": {...}, "control": {...}}: the config sections of the training logs ({} if unknown);
    a key whose value differed between the logs is None."""

    @property
    def ensemble_size(self) -> int:
        return len(self.seeds)

    def meta(self, weights_sha256: str) -> dict[str, Any]:
        return {"format_version": FORMAT_VERSION, "simcar_version": __version__, **self.spec.to_dict(),
                "features": list(self.features), "horizon_ticks": self.horizon_ticks,
                "horizon_s": self.horizon_ticks * self.sample_period_s, "sample_period_s": self.sample_period_s,
                "ensemble": self.ensemble_size, "seed": self.seeds[0], "seeds": list(self.seeds),
                "normalisation": self.normalisation.to_dict(), "training": self.training,
                "metrics": self.metrics, "trained_on": self.trained_on, "weights_sha256": weights_sha256}


def save_artifact(art: ModelArtifact, out_dir: str | Path, force: bool = False) -> Path:
    """Write the model directory atomically; an existing directory needs `force`."""
    out = Path(out_dir)
    if out.exists() and not force:
        raise SimcarError(f"{out} already exists; pass --force to replace it or choose another --out")
    if out.exists() and not (out / META_FILE).exists():
        raise SimcarError(f"{out} exists and is not a model directory; refusing to replace it, choose another --out")
    blob = save_safetensors({k: np.ascontiguousarray(v, dtype=np.float64) for k, v in art.params.items()})
    meta = art.meta(hashlib.sha256(blob).hexdigest())
    tmp = out.parent / f".{out.name}.{os.getpid()}.tmp"
    old = out.parent / f".{out.name}.{os.getpid()}.old"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        (tmp / WEIGHTS_FILE).write_bytes(blob)
        (tmp / META_FILE).write_text(dumps(meta, indent=1, digits=None) + "\n")
        if out.exists():
            os.replace(out, old)
        os.replace(tmp, out)
    except OSError as exc:
        raise SimcarError(f"cannot write model directory {out} ({exc.strerror}); choose a writable --out") from None
    finally:   # also on Ctrl-C: never lose the old model between the two renames
        if old.exists() and not out.exists():
            os.replace(old, out)
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
    return out


def _bad(path: Path, what: str) -> SimcarError:
    return SimcarError(f"model {path} {what}; retrain it with `simcar train` or pass another model directory")


def load_artifact(path: str | Path) -> ModelArtifact:
    """Read and validate a model directory."""
    path = Path(path)
    if not path.is_dir():
        raise SimcarError(f"model directory {path} does not exist; train one with `simcar train LOGS --out {path}`")
    try:
        meta = json.loads((path / META_FILE).read_text())
        blob = (path / WEIGHTS_FILE).read_bytes()
    except FileNotFoundError as exc:
        raise _bad(path, f"lacks {Path(exc.filename).name}") from None
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise _bad(path, f"has a corrupt {META_FILE}") from None
    if not isinstance(meta, dict) or meta.get("format_version") != FORMAT_VERSION:
        version = meta.get("format_version") if isinstance(meta, dict) else None
        raise _bad(path, f"has format version {version!r}, this simcar reads {FORMAT_VERSION}")
    if hashlib.sha256(blob).hexdigest() != meta.get("weights_sha256"):
        raise _bad(path, f"has a {WEIGHTS_FILE} that does not match the hash in {META_FILE} (corrupt or edited)")
    try:
        params = load_safetensors(blob)
        features = tuple(str(f) for f in meta["features"])
        spec = NetSpec(str(meta["arch"]), int(meta["n_features"]), int(meta["taps"]), int(meta["error_taps"]))
        horizon, period = int(meta["horizon_ticks"]), float(meta["sample_period_s"])
        norm = Normalisation.from_dict(meta["normalisation"])
        seeds = [int(s) for s in meta["seeds"]]
    except Exception as exc:  # any malformed field: report it as one line
        raise _bad(path, f"has a malformed {META_FILE} ({type(exc).__name__}: {exc})") from None
    _validate(path, spec, features, horizon, period, norm, params, seeds)
    return ModelArtifact(spec, features, horizon, period, norm, params, seeds,
                         meta.get("training", {}), meta.get("metrics", {}), meta.get("trained_on") or {})


def weights_sha256(path: str | Path) -> str | None:
    """The SHA-256 of a model directory's weights as its model.json records it (None: no model.json);
    what tells one trained model from another without loading it."""
    meta = Path(path) / META_FILE
    return json.loads(meta.read_text()).get("weights_sha256") if meta.exists() else None


def _validate(path: Path, spec: NetSpec, features: tuple[str, ...], horizon: int, period: float,
              norm: Normalisation, params: dict[str, np.ndarray], seeds: list[int]) -> None:
    if spec.arch not in ARCHS:
        raise _bad(path, f"has unknown architecture {spec.arch!r}")
    unknown = [f for f in features if f not in FEATURE_COLUMNS]
    if len(features) != spec.n_features or unknown or not features:
        raise _bad(path, f"lists features {list(features)} that do not fit its network")
    if horizon < 1 or not period > 0 or spec.taps < 1:
        raise _bad(path, "has a non-positive horizon, taps or sample period")
    if norm.feature_mean.shape != (spec.n_features,) or norm.feature_std.shape != (spec.n_features,) \
            or not np.all(norm.feature_std > 0) or not norm.target_std > 0:
        raise _bad(path, "has a normalisation that does not fit its features")
    if not seeds:
        raise _bad(path, "has no ensemble members")
    shapes = spec.param_shapes()
    if set(params) != set(shapes):
        raise _bad(path, f"holds tensors {sorted(params)}, expected {sorted(shapes)}")
    for name, shape in shapes.items():
        if params[name].shape != (len(seeds),) + shape:
            raise _bad(path, f"tensor {name} has shape {params[name].shape}, expected {(len(seeds),) + shape}")
        if not np.all(np.isfinite(params[name])):
            raise _bad(path, f"tensor {name} holds NaN/inf")


def check_compatible(art: ModelArtifact, sample_period_s: float | None = None,
                     columns: set[str] | None = None, where: str = "the logs") -> None:
    """Refuse a model whose sample period or features do not match what the caller has."""
    if sample_period_s is not None and abs(sample_period_s - art.sample_period_s) > 1e-9:
        raise SimcarError(f"model was trained at a {art.sample_period_s} s sample period but {where} run at "
                          f"{sample_period_s} s; train a model on logs of this rate")
    if columns is not None:
        missing = [f for f in art.features if f not in columns]
        if missing:
            raise SimcarError(f"model needs column(s) {', '.join(missing)} that {where} lack; "
                              "use logs written by this simcar")


TRAINED_ON_SECTIONS = ("actuator", "control")
"""The config sections a model depends on: the plant it learned the error of and the tracker that steered."""
NUMERICAL_KEYS = ("physics_hz", "solver_substeps")
"""Keys of those sections that set how finely the plant is integrated, not what it is (the figures are
converged in them, docs/convergence.md): a model is not checked against them."""


def trained_on_from_configs(configs: list[dict[str, Any]]) -> dict[str, Any]:
    """`trained_on` of a model from its training logs' configs (`SimConfig.to_dict()` each).

    Empty when a log carries no config; a key whose value differs between logs is None (mixed).
    """
    if not configs or any(not isinstance(c, dict) or any(s not in c for s in TRAINED_ON_SECTIONS) for c in configs):
        return {}
    out: dict[str, Any] = {}
    for section in TRAINED_ON_SECTIONS:
        first = configs[0][section]
        out[section] = {k: (v if all(c[section].get(k) == v for c in configs) else None) for k, v in first.items()}
    return out


def training_mismatch(art: ModelArtifact, run_config: dict[str, Any]) -> list[str]:
    """'[section] key = trained, this run uses value' for every trained_on key the run differs in."""
    diffs = []
    for section in TRAINED_ON_SECTIONS:
        for key, trained in (art.trained_on.get(section) or {}).items():
            if key in NUMERICAL_KEYS:
                continue
            used = run_config.get(section, {}).get(key)
            same = (trained == used if not isinstance(trained, float) or not isinstance(used, (int, float))
                    else abs(trained - used) <= 1e-9 * max(1.0, abs(trained)))
            if trained is not None and not same:
                diffs.append(f"[{section}] {key} = {toml_value(trained)}, this run uses {toml_value(used)}")
    return diffs

