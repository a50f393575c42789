"""The one place a learned compensator is loaded from a model folder for the closed loop: the model is
read and validated once (`simcar.learn.nn.artifact.load_artifact`: it exists, is whole, is of this
format), checked once against the run (`check_compatible`: the control period and the logged columns;
the horizon the compensator can use), and its training actuator and tracker compared with the run's."""
from __future__ import annotations

import sys
from pathlib import Path

from simcar.config import SimConfig
from simcar.control.compensators import LearnedCompensator
from simcar.errors import SimcarError
from simcar.logs import EXTRA_COLUMNS, REQUIRED_COLUMNS
from simcar.resources import display_path

MAX_HORIZON_S = 2.0
"""The longest prediction horizon eq. (5) is used with (s)."""

_WARNED: set[str] = set()


def check_trained_on(predictor, path: Path, cfg: SimConfig, strict: bool = False) -> None:
    """Warn in one line on stderr (SimcarError with `strict`) when the run's actuator or tracker
    differs from the one the model was trained on, or when the model does not record it."""
    from simcar.learn.nn.artifact import training_mismatch

    art, path = predictor.artifact, display_path(path)
    if not art.trained_on:
        problem = f"model {path} does not record the actuator it was trained on"
    else:
        diffs = training_mismatch(art, cfg.to_dict())
        if not diffs:
            return
        problem = f"model {path} was trained with {'; '.join(diffs)}"
    if strict:
        raise SimcarError(f"{problem}; retrain it for this actuator or drop --strict")
    if problem not in _WARNED:
        _WARNED.add(problem)
        print(f"warning: {problem}; pass --strict to refuse", file=sys.stderr)


def load_compensator_predictor(model_dir: str | Path, cfg: SimConfig, strict: bool = False, check: bool = True):
    """The model in `model_dir` as an OnlinePredictor fit for this run (SimcarError otherwise). With `check`
    a model trained on another actuator or tracker warns (refused with `strict`)."""
    from simcar.learn.nn.artifact import check_compatible
    from simcar.learn.nn.infer import load_predictor

    path = Path(model_dir)
    predictor = load_predictor(path)
    period = cfg.control.control_period_s
    check_compatible(predictor.artifact, period, set(REQUIRED_COLUMNS + EXTRA_COLUMNS),
                     f"the simulation (model {display_path(path)})")
    if not 1 <= predictor.horizon_ticks <= MAX_HORIZON_S / period:
        raise SimcarError(f"model {path} predicts {predictor.horizon_ticks} ticks ahead; the compensator needs "
                          f"1 to {int(MAX_HORIZON_S / period)} ticks")
    if check:
        check_trained_on(predictor, path, cfg, strict)
    return predictor


def build_learned(model_dir: str | Path, cfg: SimConfig, strict: bool = False, check: bool = True,
                  adaptive: bool = False) -> LearnedCompensator:
    """The paper's compensator (TDNN prediction + eq. (5)) on the model in `model_dir`; `adaptive` adds the
    online correction of its prediction (simcar.control.adaptation)."""
    correction = None
    if adaptive:
        from simcar.control.adaptation import PredictionCorrection
        correction = PredictionCorrection(cfg.control.control_period_s)
    return LearnedCompensator(load_compensator_predictor(model_dir, cfg, strict, check), cfg, correction)
