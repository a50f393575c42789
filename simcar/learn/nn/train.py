"""`simcar train`: an ensemble that predicts e(t + tau), trained as one vectorised model.

All N members train together on the same mini-batches (`nets.PackedMlp`: every
layer one matmul over all members; the LSTM in batched matmuls with a member
axis); the loss is the sum of the members' losses, so each member's gradient,
Adam state and early stopping are its own. Member i starts from seed `seed + i`
(initial weights); the batch order is drawn from `seed`, so training N members
together gives the same weights as training them one by one with that order
(to float32 rounding). Adam (lr 0.001, paper, in mini-batches of up to 128
samples; large training sets train in batches of up to 512 at up to 0.016),
loss 1/2 mean squared error (eq. 4), early stopping on the validation split:
each member keeps its best-validation weights. The history records the
members' mean training and validation loss per epoch (learning curves).
How long it takes is `make bench`'s (docs/benchmarks.md).
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from simcar.runtime import machine
from simcar.errors import SimcarError
from simcar.logs import Log
from simcar.learn.training_logs import common_period_s, load_logs, log_fingerprint, logs_fingerprint
from simcar.learn.nn.artifact import ModelArtifact, save_artifact, trained_on_from_configs
from simcar.learn.nn.data import (COMPENSATION, ERROR_COLUMNS, SPLIT_FRACTIONS, Normalisation, Windows,
                                  horizon_ticks, prefix_per_log, resolve_features, run_splits, split_summary,
                                  split_windows)
from simcar.learn.nn.scoring import case_score_lines, free_run_scores, strip_arrays, test_spans, window_scores
from simcar.learn.nn.spec import NetSpec

LEARNING_RATE = 0.001
"""Adam's learning rate at batches of up to LR_REFERENCE_BATCH samples (the paper's)."""
LR_REFERENCE_BATCH = 128
BATCH_SIZE = 512
LARGE_BATCH_LR = 0.016
"""Adam's learning rate at BATCH_SIZE, from a sweep on the default collection's validation runs
(0.004 to 0.024 at 60 epochs: validation RMSE lowest at 0.016); batches in between interpolate."""
MIN_BATCHES_PER_EPOCH = 50
"""Smaller training sets get smaller batches (down to 8) so that an epoch still takes ~50 Adam steps."""
MAX_EPOCHS: dict[str, int] = {"tdnn": 60, "bp": 60, "narx": 60, "lstm": 10, "linear": 0, "arx": 0}
"""0: fitted in closed form (the linear models)."""
PATIENCE: dict[str, int] = {"tdnn": 15, "bp": 15, "narx": 15, "lstm": 4, "linear": 0, "arx": 0}
RIDGE_LAMBDAS: tuple[float, ...] = tuple(10.0 ** k for k in range(-4, 5))
"""The ridge penalties a linear model tries (on standardised inputs, per training sample); the one with the
lowest validation MSE is kept."""
TORCH_THREADS = 1
"""Threads `fit_ensemble` sets for torch: the networks are tiny, so more threads only add overhead."""


@dataclass(frozen=True)
class FitSettings:
    """Optimiser settings of one training run."""

    max_epochs: int
    patience: int | None   # None: no early stopping (fixed epochs, for benchmarks)
    batch_size: int | None = None   # None: BATCH_SIZE, smaller for small training sets
    lr: float | None = None         # None: lr_for(the batch)

    def batch_for(self, n_train: int) -> int:
        if self.batch_size is not None:
            return self.batch_size
        return int(np.clip(n_train // MIN_BATCHES_PER_EPOCH, 8, BATCH_SIZE))

    def lr_for(self, batch: int) -> float:
        """LEARNING_RATE up to LR_REFERENCE_BATCH samples a batch, LARGE_BATCH_LR at BATCH_SIZE, linear between."""
        if self.lr is not None:
            return self.lr
        return float(np.interp(batch, [LR_REFERENCE_BATCH, BATCH_SIZE], [LEARNING_RATE, LARGE_BATCH_LR]))


def _tensors(spec: NetSpec, norm: Normalisation, w: Windows) -> tuple[Any, Any]:
    """Prepared network inputs and standardised targets of a block, as torch tensors."""
    from simcar.learn.nn.nets import DTYPES, prepare, torch
    x, e = norm.inputs(w)
    dtype = DTYPES[spec.arch]
    return (prepare(spec, torch.as_tensor(x, dtype=dtype), torch.as_tensor(e, dtype=dtype)).contiguous(),
            torch.as_tensor(norm.target(w.y), dtype=dtype))


EVAL_CHUNK = 1024
"""Validation samples per forward pass (keeps the LSTM's gates in cache)."""


def _val_loss(predict, xv: Any, yv: Any) -> Any:
    """Per-member 1/2 MSE on the validation samples, (E,), evaluated in chunks; `predict` gives (E, B)."""
    total = sum(((predict(xv[i:i + EVAL_CHUNK]) - yv[i:i + EVAL_CHUNK]) ** 2).sum(dim=1)
                for i in range(0, len(yv), EVAL_CHUNK))
    return 0.5 * total / len(yv)


def fit_ensemble(spec: NetSpec, norm: Normalisation, train: Windows, val: Windows, seeds: list[int],
                 settings: FitSettings, progress: bool = False,
                 order_seed: int | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Train len(seeds) members at once; returns their best-validation weights (E, ...) and a history.

    Member i starts from seed `seeds[i]`; all members see the same mini-batches, in an order drawn
    from `order_seed` (None: seeds[0]), so each batch is gathered once and every layer is one matmul.
    """
    from tqdm import tqdm
    from simcar.learn.nn.nets import PackedMlp, forward, init_ensemble, torch
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(TORCH_THREADS)
    generators = [torch.Generator().manual_seed(int(s)) for s in seeds]
    order = torch.Generator().manual_seed(int(seeds[0] if order_seed is None else order_seed))
    initial = init_ensemble(spec, generators)
    if spec.arch == "lstm":
        theta = [v.requires_grad_(True) for v in initial.values()]
        def predict(inp):   # (E, B)
            return forward(spec, dict(zip(initial, theta)), inp)
        def loss_and_grad(x_batch, y_batch) -> float:
            loss = 0.5 * ((predict(x_batch) - y_batch) ** 2).mean(dim=1).sum()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            return float(loss.detach())
        def member_params():
            return {k: v.detach().clone() for k, v in zip(initial, theta)}
    else:   # the packed MLP: gradients by hand (nets.PackedMlp.loss_and_grad)
        packed = PackedMlp(initial)
        theta = [packed.theta]
        theta[0].grad = torch.zeros_like(packed.theta)
        def predict(inp):
            return packed.forward(theta[0], inp).T
        def loss_and_grad(x_batch, y_batch) -> float:
            return packed.loss_and_grad(theta[0], x_batch, y_batch, theta[0].grad)
        def member_params():
            return packed.unpack(theta[0])
    xt, yt = _tensors(spec, norm, train)
    xv, yv = _tensors(spec, norm, val)
    n, n_members = len(yt), len(seeds)
    batch = settings.batch_for(n)
    lr = settings.lr_for(batch)
    opt = torch.optim.Adam(theta, lr=lr, foreach=True)
    best = member_params()
    best_loss = torch.full((n_members,), float("inf"), dtype=yt.dtype)
    best_epoch = torch.zeros(n_members, dtype=torch.long)
    with torch.no_grad():
        initial_val_loss = _val_loss(predict, xv, yv)
    bar = tqdm(range(settings.max_epochs), desc=f"train {spec.arch} x{n_members}", unit="epoch",
               disable=not progress, file=sys.stderr, mininterval=1.0)
    epochs_run = 0
    train_curve, val_curve = [], []
    for epoch in bar:
        perm = torch.randperm(n, generator=order)
        x_epoch, y_epoch = xt[perm], yt[perm]
        epoch_loss = 0.0
        for start in range(0, n, batch):
            x_batch, y_batch = x_epoch[start:start + batch], y_epoch[start:start + batch]
            loss = loss_and_grad(x_batch, y_batch)
            opt.step()
            epoch_loss += loss * len(y_batch)
        epochs_run = epoch + 1
        with torch.no_grad():
            val_loss = _val_loss(predict, xv, yv)
            train_curve.append(epoch_loss / (n * n_members))
            val_curve.append(float(val_loss.mean()))
            improved = val_loss < best_loss
            best_loss = torch.where(improved, val_loss, best_loss)
            best_epoch = torch.where(improved, torch.full_like(best_epoch, epoch), best_epoch)
            if bool(improved.any()):
                for k, v in member_params().items():
                    best[k][improved] = v[improved]
        val_rmse = float(torch.sqrt(2 * best_loss).mean()) * norm.target_std
        bar.set_postfix(val_rmse_rad=f"{val_rmse:.4f}")
        if settings.patience is not None and bool(torch.all(epoch - best_epoch >= settings.patience)):
            break
    bar.close()
    history = {"batch_size": batch, "lr": lr, "epochs_run": epochs_run, "best_epoch": (best_epoch + 1).tolist(),
               "initial_val_loss": initial_val_loss.tolist(), "best_val_loss": best_loss.tolist(),
               "train_loss_per_epoch": [round(v, 6) for v in train_curve],
               "val_loss_per_epoch": [round(v, 6) for v in val_curve]}
    return {k: v.numpy().astype(np.float64) for k, v in best.items()}, history


def fit_ridge(spec: NetSpec, norm: Normalisation, train: Windows,
              val: Windows) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A linear model's weights (one member) by ridge regression on the standardised flat rows, its penalty
    the RIDGE_LAMBDAS one with the lowest validation MSE (the intercept is not penalised); and a history."""
    def rows(w: Windows) -> tuple[np.ndarray, np.ndarray]:
        x, e = norm.inputs(w)
        return np.concatenate([x.reshape(len(x), -1), e], axis=1), norm.target(w.y)
    xt, yt = rows(train)
    xv, yv = rows(val)
    mean_x, mean_y = xt.mean(axis=0), yt.mean()
    xc, yc = xt - mean_x, yt - mean_y
    gram, cross = xc.T @ xc, xc.T @ yc
    scores = []
    for lam in RIDGE_LAMBDAS:
        w = np.linalg.solve(gram + lam * len(yt) * np.eye(len(gram)), cross)
        b = mean_y - mean_x @ w
        scores.append((0.5 * float(np.mean((xv @ w + b - yv) ** 2)), lam, w, b))
    val_loss, lam, w, b = min(scores, key=lambda s: s[0])
    history = {"ridge_lambda": lam, "ridge_val_loss": {f"{s[1]:g}": s[0] for s in scores},
               "epochs_run": 0, "best_epoch": [0], "best_val_loss": [val_loss],
               "initial_val_loss": [0.5 * float(np.mean((yv - mean_y) ** 2))],
               "train_loss_per_epoch": [], "val_loss_per_epoch": []}
    return {"w": w[None, :, None].astype(np.float64), "b": np.array([[b]], dtype=np.float64)}, history


def fit_members_one_by_one(spec: NetSpec, norm: Normalisation, train: Windows, val: Windows, seeds: list[int],
                           settings: FitSettings) -> dict[str, np.ndarray]:
    """The same ensemble trained as a Python loop over members (the reference and the benchmark's baseline)."""
    members = [fit_ensemble(spec, norm, train, val, [s], settings, order_seed=seeds[0])[0] for s in seeds]
    return {k: np.concatenate([m[k] for m in members]) for k in members[0]}


def train_model(logs: list[Log], arch: str = "tdnn", features: list[str] | tuple[str, ...] | None = None,
                taps: int | None = None, horizon: int | None = None, ensemble: int = 10, seed: int = 0,
                max_epochs: int | None = None, patience: int | None = -1, case: str = "all",
                max_train_samples: int | None = None, progress: bool = False) -> ModelArtifact:
    """Train an ensemble on `logs` and score it on their test split; `horizon` in ticks (None: analyze's delay).

    The split is by whole run (`data.run_splits`). `case` keeps only straight or curve targets;
    `max_train_samples` keeps a contiguous prefix of each training run's samples (Table II).
    `patience=-1` uses the architecture's default.
    """
    if ensemble < 1:
        raise SimcarError(f"--ensemble {ensemble} must be at least 1")
    feats = resolve_features(features)
    spec = NetSpec.make(arch, len(feats), taps)
    if horizon is None:
        from simcar.learn.analysis import default_horizon_ticks
        horizon = default_horizon_ticks(logs)
    period = common_period_s(logs)
    settings = FitSettings(max_epochs or MAX_EPOCHS[arch], PATIENCE[arch] if patience == -1 else patience)
    splits, split_by = run_splits(logs)
    blocks = split_windows(logs, feats, spec.taps, spec.error_taps, horizon, case, splits)
    if max_train_samples is not None:
        blocks["train"] = prefix_per_log(blocks["train"], max_train_samples)
    for name, w in blocks.items():
        if len(w) < 2:
            raise SimcarError(f"only {len(w)} {case} sample(s) in the {name} block; use more or longer logs")
    norm = Normalisation.fit(blocks["train"])
    if spec.linear:   # closed form: one member, whatever --ensemble (more would be copies)
        seeds = [seed]
        params, history = fit_ridge(spec, norm, blocks["train"], blocks["val"])
    else:
        seeds = [seed + i for i in range(ensemble)]
        params, history = fit_ensemble(spec, norm, blocks["train"], blocks["val"], seeds, settings, progress)
    extra = (COMPENSATION,) if all(COMPENSATION in lg.columns for lg in logs) else ()
    used = tuple(dict.fromkeys(("t",) + feats + ERROR_COLUMNS + extra))
    prints = [log_fingerprint(lg, used) for lg in logs]
    training = {"logs": [{"name": lg.path.name if lg.path else "", "rows": len(lg), "fingerprint": fp, "split": sp}
                         for lg, fp, sp in zip(logs, prints, splits)],
                "fingerprint": logs_fingerprint(prints), "fingerprint_columns": list(used),
                "case": case, "split_by": split_by,
                "split": list(SPLIT_FRACTIONS) if split_by == "block" else split_summary(logs, splits),
                "target": "nominal - measured + compensation(t - horizon)",
                "n_train": len(blocks["train"]), "n_val": len(blocks["val"]), "n_test": len(blocks["test"]),
                "machine": machine.signature(),
                "optimizer": "ridge" if spec.linear else "adam",
                "max_epochs": settings.max_epochs, "patience": settings.patience, **history}
    art = ModelArtifact(spec, feats, int(horizon), period, norm, params, seeds, training, {},
                        trained_on_from_configs([lg.meta.get("config") for lg in logs]))
    art.metrics = {"test": strip_arrays(window_scores(art, blocks["test"])),   # validation: best_val_loss
                   "val_spread_rad": spread_quantiles(art, blocks["val"])}
    if spec.error_taps:   # fed back its own errors: also scored in free run
        spans = test_spans(logs, splits, case)
        art.metrics["test_free_run"] = strip_arrays(free_run_scores(art, logs, spans))
    return art


def timed_train(logs: list[Log], job: dict[str, Any]) -> tuple[ModelArtifact, float]:
    """`train_model(logs, **job)` and its wall time (s)."""
    t0 = time.perf_counter()
    art = train_model(logs, **job)
    return art, time.perf_counter() - t0


_worker_logs: list[Log] = []
"""The logs a `train_models` worker trains on, sent once when it starts (not with every job)."""


def _hold_logs(logs: list[Log]) -> None:
    global _worker_logs
    _worker_logs = logs


def _timed_train_held(job: dict[str, Any]) -> tuple[ModelArtifact, float]:
    return timed_train(_worker_logs, job)


def train_models(logs: list[Log], jobs: list[dict[str, Any]], workers: int = 1) -> list[tuple[ModelArtifact, float]]:
    """`timed_train` of each job, returned in the jobs' order; on `workers` fresh processes when more
    than one (the same artifacts bit for bit: each trains on one torch thread either way), each sent
    the logs once. The pool starts the largest training sets first (`max_train_samples`; none: all
    of them), so that its last job is a short one."""
    if workers <= 1 or len(jobs) <= 1:
        return [timed_train(logs, job) for job in jobs]
    from simcar.runtime.pools import worker_pool
    size = [job.get("max_train_samples") or math.inf for job in jobs]
    with worker_pool(min(workers, len(jobs)), "spawn", _hold_logs, (logs,)) as pool:
        futures = {i: pool.submit(_timed_train_held, jobs[i]) for i in sorted(range(len(jobs)), key=lambda i: -size[i])}
        return [futures[i].result() for i in range(len(jobs))]


def spread_quantiles(art: ModelArtifact, windows: Windows) -> dict[str, float]:
    """The members' standard deviation about their mean (rad) over `windows`: its 50th, 95th and 99th
    percentiles, the scale an online guard compares a tick's spread with (simcar.control.authority)."""
    from simcar.learn.nn.infer import predict_members
    spread = predict_members(art, windows).std(axis=0)
    return {f"p{q}": float(np.percentile(spread, q)) for q in (50, 95, 99)}


def default_out_dir(arch: str) -> Path:
    return Path("models") / arch


def main(args) -> int:
    if args.residual_of:
        return main_residual(args)
    feats = resolve_features(args.features)
    spec = NetSpec.make(args.arch, len(feats), args.taps)
    if args.ensemble < 1:
        raise SimcarError(f"--ensemble {args.ensemble} must be at least 1")
    out = Path(args.out) if args.out else default_out_dir(args.arch)
    if out.exists() and not args.force:
        raise SimcarError(f"{out} already exists; pass --force to replace it or choose another --out")
    if args.epochs is not None and args.epochs < 1:
        raise SimcarError(f"--epochs {args.epochs} must be at least 1")
    needed = feats + ERROR_COLUMNS + (("steering_wheel_angle_cmd",) if args.horizon is None else ())
    logs = load_logs(args.logs, needed)
    period = common_period_s(logs)
    horizon = None if args.horizon is None else horizon_ticks(args.horizon, period)
    t0 = time.perf_counter()
    try:
        art = train_model(logs, args.arch, feats, spec.taps, horizon, args.ensemble, args.seed, args.epochs,
                          progress=True)
    except KeyboardInterrupt:
        print(f"simcar train: interrupted before the model was saved; {out} "
              f"{'is unchanged' if out.exists() else 'was not created'}", file=sys.stderr)
        return 130
    seconds = time.perf_counter() - t0
    save_artifact(art, out, force=args.force)
    t, m = art.training, art.metrics["test"]
    print(f"{args.arch} x{args.ensemble}: features {', '.join(feats)}; taps {spec.taps}; horizon "
          f"{art.horizon_ticks} ticks ({art.horizon_ticks * period:g} s)")
    print(f"samples train/val/test {t['n_train']}/{t['n_val']}/{t['n_test']} (split by "
          f"{'whole run' if t['split_by'] == 'run' else 'time blocks of each log'}); {t['epochs_run']} epochs in "
          f"{seconds:.1f} s")
    print("\n".join(case_score_lines("test", m)))
    print(f"wrote {out}")
    return 0


def residual_columns(features: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """The log columns a learned actuator residual on `features` is trained from."""
    from simcar.learn.actuator_id import COMMAND, MEASURED
    return tuple(dict.fromkeys((*features, *ERROR_COLUMNS, COMMAND, MEASURED)))


def train_residual(logs: list[Log], fit: dict[str, Any], arch: str = "tdnn", features: list[str] | tuple[str, ...] | None = None,
                   taps: int | None = None, ensemble: int = 10, seed: int = 0, max_epochs: int | None = None,
                   progress: bool = False) -> ModelArtifact:
    """An ensemble learning the identified actuator model `fit`'s error h ticks ahead (h: its dead time in
    whole ticks, simcar.learn.actuator_residual) from `logs` (any tracker's, any learned term in the loop:
    the target depends only on the commands sent and the angle measured); its model.json records the fit
    and the identified model's RMSE per step on the test runs. `features` None: RESIDUAL_FEATURES."""
    from simcar.learn.actuator_residual import RESIDUAL_FEATURES, horizon_of, multi_step_rmse, residual_logs
    h = horizon_of(fit)
    art = train_model(residual_logs(logs, fit, h), arch, list(features or RESIDUAL_FEATURES), taps, h, ensemble, seed,
                      max_epochs, progress=progress)
    art.training["target"] = f"identified actuator model's error yhat(t+{h}|t) - y(t+{h}) (rad)"
    art.training["actuator_fit"] = fit
    test = [lg for lg, sp in zip(logs, run_splits(logs)[0]) if sp == "test"] or logs
    art.metrics["linear_model_rmse_per_step_rad"] = multi_step_rmse(test, fit, h)
    return art


def main_residual(args) -> int:
    """`simcar train LOGS --residual-of actuator.json`: learn the identified actuator model's error
    (simcar.learn.actuator_residual) h ticks ahead, h = its dead time in ticks; a model for `[mpc]
    actuator_residual_model`."""
    from simcar.learn.actuator_id import read_identified
    from simcar.learn.actuator_residual import RESIDUAL_FEATURES, horizon_of
    fit = read_identified(args.residual_of, "--residual-of")["fit"]
    feats = resolve_features(args.features or list(RESIDUAL_FEATURES))
    out = Path(args.out) if args.out else Path("models") / "actuator_residual"
    if out.exists() and not args.force:
        raise SimcarError(f"{out} already exists; pass --force to replace it or choose another --out")
    logs = load_logs(args.logs, residual_columns(feats))
    common_period_s(logs)   # one control period across the logs, else SimcarError
    if horizon_of(fit) < 1:
        raise SimcarError(f"{args.residual_of} identifies no whole tick of dead time: the MPC then has no pipeline "
                          "for a learned residual to correct; there is nothing to train")
    art = train_residual(logs, fit, args.arch, feats, args.taps, args.ensemble, args.seed, args.epochs, progress=True)
    h = art.horizon_ticks
    save_artifact(art, out, force=args.force)
    m = art.metrics["test"]["all"]
    linear = art.metrics["linear_model_rmse_per_step_rad"]
    print(f"actuator residual, {args.arch} x{args.ensemble}, horizon {h} ticks: features {', '.join(feats)}")
    print(f"identified model's RMSE on the test runs, steps 1..{h}: " + ", ".join(f"{r:.4f}" for r in linear)
          + f" rad; with the learned residual at step {h}: {m['rmse']:.4f} rad (CC {m['cc']:.3f}, CE {m['ce']:.3f} "
          "of the residual)")
    print(f"wrote {out}")
    return 0
