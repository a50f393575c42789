"""NumPy inference: batched ensemble forward passes, NARX free run, and the
`OnlinePredictor` the compensator calls once per control tick. No torch.

`OnlinePredictor` keeps its own buffer of raw feature rows (and, for NARX, a ring
of measured errors), folds the standardisation into the first layer, stacks the
members' weights (the hidden layers become block-diagonal matrices) and
preallocates every buffer, so a tick costs a handful of small matmuls and
allocates no array. After each step it also holds `last_spread_rad` (the
members' standard deviation) and, computed when read, `last_range_excess` (how
far this tick's features lie outside their training range, in training standard
deviations; 0 inside).
"""
from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from simcar.logs import Log
from simcar.learn.nn.artifact import ModelArtifact, load_artifact
from simcar.learn.nn.data import MEASURED, NOMINAL, Windows, target_error
from simcar.learn.nn.spec import LSTM_HIDDEN


LSTM_CHUNK = 256
"""Samples per chunk of the batched NumPy LSTM."""

ROW_BUFFER = 256
"""Ticks between two moves of `OnlinePredictor`'s feature window to the front of its buffer."""


def _sigmoid(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Logistic function via tanh (no overflow)."""
    out = np.multiply(x, 0.5, out=out)
    np.tanh(out, out=out)
    out += 1.0
    out *= 0.5
    return out


def forward_standardised(art: ModelArtifact, x_norm: np.ndarray, e_norm: np.ndarray) -> np.ndarray:
    """Per-member standardised predictions (E, S) for standardised windows (S, taps, F) and errors (S, q)."""
    p = art.params
    if art.spec.arch == "lstm":
        if len(x_norm) > LSTM_CHUNK:   # chunks keep the (members, samples, 4 x hidden) gates in cache
            return np.concatenate([forward_standardised(art, x_norm[i:i + LSTM_CHUNK], e_norm[i:i + LSTM_CHUNK])
                                   for i in range(0, len(x_norm), LSTM_CHUNK)], axis=1)
        n_members, batch, taps = p["w_ih"].shape[0], x_norm.shape[0], x_norm.shape[1]
        h = np.zeros((n_members, batch, LSTM_HIDDEN))
        c = np.zeros_like(h)
        for j in range(taps):
            gates = np.matmul(x_norm[:, j], p["w_ih"]) + p["b"][:, None, :] + np.matmul(h, p["w_hh"])
            i, f, g, o = np.split(gates, 4, axis=-1)
            c = _sigmoid(f) * c + _sigmoid(i) * np.tanh(g)
            h = _sigmoid(o) * np.tanh(c)
        return (np.matmul(h, p["w_out"]) + p["b_out"][:, None, :])[..., 0]
    inp = x_norm.reshape(len(x_norm), -1)
    if e_norm.shape[1]:
        inp = np.concatenate([inp, e_norm], axis=1)
    if art.spec.linear:
        return (np.matmul(inp, p["w"]) + p["b"][:, None, :])[..., 0]
    h = np.tanh(np.matmul(inp, p["w1"]) + p["b1"][:, None, :])
    h = np.tanh(np.matmul(h, p["w2"]) + p["b2"][:, None, :])
    return (np.matmul(h, p["w3"]) + p["b3"][:, None, :])[..., 0]


def predict_members(art: ModelArtifact, windows: Windows) -> np.ndarray:
    """Each member's prediction of e(t + horizon) in rad, (E, S)."""
    x_norm, e_norm = art.normalisation.inputs(windows)
    n = art.normalisation
    return forward_standardised(art, x_norm, e_norm) * n.target_std + n.target_mean


def predict_windows(art: ModelArtifact, windows: Windows) -> np.ndarray:
    """Ensemble-mean prediction of e(t + horizon) in rad for each sample, (S,) (NARX: one step ahead)."""
    return predict_members(art, windows).mean(axis=0)


def narx_free_run(art: ModelArtifact, log: Log, start: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
    """NARX (or ARX) in closed loop over rows [start, stop): past errors are the model's own predictions.

    Each member feeds back its own predictions; errors at rows with no prediction yet (the first
    span + horizon rows) are the measured ones. Returns (current rows k, ensemble mean of e(k + h)).
    """
    spec, h, norm, p = art.spec, art.horizon_ticks, art.normalisation, art.params
    rows = np.arange(start + spec.span - 1, stop - h)
    if len(rows) == 0:
        return rows, np.zeros(0)
    data = (np.stack([log.columns[f] for f in art.features], axis=1) - norm.feature_mean) / norm.feature_std
    x_flat = np.stack([data[rows - spec.taps + 1 + j] for j in range(spec.taps)], axis=1).reshape(len(rows), -1)
    n_x, q = x_flat.shape[1], spec.error_taps
    first, bias = ("w", "b") if spec.linear else ("w1", "b1")
    x_part = np.matmul(x_flat, p[first][:, :n_x]) + p[bias][:, None, :]      # (E, S, h1), or (E, S, 1)
    w1e = p[first][:, n_x:]
    fed = np.tile((target_error(log, h) - norm.target_mean) / norm.target_std, (art.ensemble_size, 1))
    out = np.empty(len(rows))
    for n, k in enumerate(rows):
        hid = x_part[:, n] + np.einsum("eq,eqh->eh", fed[:, k - q + 1:k + 1], w1e)
        if spec.linear:   # an ARX: the output itself
            members = hid[:, 0]
        else:
            hid = np.tanh(np.einsum("eh,ehg->eg", np.tanh(hid), p["w2"]) + p["b2"])
            members = np.einsum("eg,eg->e", hid, p["w3"][:, :, 0]) + p["b3"][:, 0]
        fed[:, k + h] = members
        out[n] = members.mean() * norm.target_std + norm.target_mean
    return rows, out


class OnlinePredictor:
    """Per-tick ensemble-mean prediction of e(t + horizon) (rad) from log-style rows."""

    def __init__(self, art: ModelArtifact, spread: bool = True) -> None:
        """`spread=False`: `last_spread_rad` stays NaN (the ensemble mean alone, for timing it apart)."""
        self.artifact = art
        self._with_spread = spread
        self.features: tuple[str, ...] = tuple(art.features)
        self.horizon_ticks: int = int(art.horizon_ticks)
        self.sample_period_s: float = float(art.sample_period_s)
        spec, norm, p = art.spec, art.normalisation, art.params
        self._arch, self._taps, self._q = spec.arch, spec.taps, spec.error_taps
        self._linear = spec.linear
        self._span = spec.span
        n_members, n_feat = art.ensemble_size, spec.n_features
        self._scale = 1.0 / norm.feature_std
        self._offset = norm.feature_mean / norm.feature_std
        self._t_std, self._t_mean = norm.target_std, norm.target_mean
        # the feature rows: a long buffer written once per tick, whose last `taps - 1` rows move to the
        # front when it fills (every ROW_BUFFER ticks), so the window is always one contiguous slice,
        # whose view is made here; each row ends in a constant 1, which carries the first layer's bias
        # (spread over the taps)
        self._n_feat = n_feat
        self._get_values = operator.itemgetter(*self.features)
        rows = self._taps - 1 + ROW_BUFFER
        self._xbuf = np.zeros((rows, n_feat + 1))
        first = self._taps - 1   # the buffer's first row that can be the newest one
        self._xwin = [None] * first + [self._xbuf[k - first:k + 1, :n_feat] for k in range(first, rows)]
        self._xflat = [None] * first + [self._xbuf[k - first:k + 1].reshape(-1) for k in range(first, rows)]
        self._ebuf = np.zeros(2 * max(self._q, 1))
        self._ewin = [self._ebuf[i + 1:i + 1 + self._q] for i in range(max(self._q, 1))]
        if self._arch == "lstm":
            self._w_ih = np.ascontiguousarray(np.moveaxis(p["w_ih"], 0, 1).reshape(n_feat, -1))
            self._b = p["b"].reshape(-1)
            self._w_hh, self._w_out = p["w_hh"], p["w_out"][:, :, 0] * self._t_std
            self._b_out = p["b_out"][:, 0] * self._t_std + self._t_mean
            self._xnorm = np.zeros((self._taps, n_feat))
            self._xproj = np.zeros((self._taps, n_members * 4 * LSTM_HIDDEN))
            self._h = np.zeros((n_members, 1, LSTM_HIDDEN))
            self._c = np.zeros((n_members, LSTM_HIDDEN))
            self._gates = np.zeros((n_members, 1, 4 * LSTM_HIDDEN))
            self._sig = np.zeros((n_members, 4 * LSTM_HIDDEN))
            self._members = np.zeros(n_members)
        elif spec.linear:
            self._init_linear(p, n_members, n_feat)
        else:
            # the MLP as three dense products over the stacked members, each bias folded into its
            # matrix as the row of a constant 1 at the end of the input vector
            h1, h2 = p["w1"].shape[2], p["w2"].shape[2]
            w1 = np.moveaxis(p["w1"], 0, 1).reshape(p["w1"].shape[1], n_members * h1)   # (D, E*h1)
            n_x = self._taps * n_feat
            x_scale = np.tile(self._scale, self._taps)
            x_offset = np.tile(self._offset, self._taps)
            b1 = p["b1"].reshape(-1) - x_offset @ w1[:n_x]
            self._w1e = np.ascontiguousarray(w1[n_x:] / self._t_std)
            b1 = b1 - (self._t_mean / self._t_std) * w1[n_x:].sum(axis=0)
            w1x = np.empty((self._taps, n_feat + 1, n_members * h1))
            w1x[:, :n_feat] = (w1[:n_x] * x_scale[:, None]).reshape(self._taps, n_feat, -1)
            w1x[:, n_feat] = b1 / self._taps
            self._w1x = w1x.reshape(self._taps * (n_feat + 1), -1)
            w2 = np.zeros((n_members * h1 + 1, n_members * h2))
            for m in range(n_members):
                w2[m * h1:(m + 1) * h1, m * h2:(m + 1) * h2] = p["w2"][m]
            w2[-1] = p["b2"].reshape(-1)
            self._w2 = w2
            # member outputs in rad, and one more column: their mean (the mean of linear maps is linear)
            w3 = np.zeros((n_members * h2 + 1, n_members + 1))
            for m in range(n_members):
                w3[m * h2:(m + 1) * h2, m] = p["w3"][m, :, 0] * self._t_std
            w3[-1, :n_members] = p["b3"][:, 0] * self._t_std + self._t_mean
            w3[:, n_members] = w3[:, :n_members].mean(axis=1)
            self._w3 = w3
            self._out = np.zeros(n_members + 1)
            self._h1 = np.ones(n_members * h1 + 1)   # the last element stays 1 (the next layer's bias)
            self._h1e = np.zeros(n_members * h1)
            self._h2 = np.ones(n_members * h2 + 1)
            self._h1_act, self._h2_act = self._h1[:-1], self._h2[:-1]
            self._members = self._out[:n_members]   # a view
        self._mean_weights = np.full(n_members, 1.0 / n_members)
        self._values: list[float] = []
        lo, hi = norm.feature_min, norm.feature_max
        self._range = None if lo is None or hi is None else (np.asarray(lo), np.asarray(hi), norm.feature_std)
        self.reset()

    def _init_linear(self, p: dict[str, np.ndarray], n_members: int, n_feat: int) -> None:
        """A linear model as one product over the feature window (its standardisation, the intercept and the
        output scale folded in, the intercept spread over the taps' constant 1s) plus one over the past errors;
        the members' outputs in rad and, in one more column, their mean."""
        w = np.moveaxis(p["w"][..., 0], 0, 1)   # (D, E)
        n_x = self._taps * n_feat
        x_scale, x_offset = np.tile(self._scale, self._taps), np.tile(self._offset, self._taps)
        bias = (p["b"][:, 0] - x_offset @ w[:n_x]) * self._t_std + self._t_mean - self._t_mean * w[n_x:].sum(axis=0)
        wx = np.empty((self._taps, n_feat + 1, n_members))
        wx[:, :n_feat] = (w[:n_x] * x_scale[:, None] * self._t_std).reshape(self._taps, n_feat, -1)
        wx[:, n_feat] = bias / self._taps
        wx = wx.reshape(self._taps * (n_feat + 1), n_members)
        we = w[n_x:]
        self._lin_x = np.concatenate([wx, wx.mean(axis=1, keepdims=True)], axis=1)
        self._lin_e = np.concatenate([we, we.mean(axis=1, keepdims=True)], axis=1)
        self._out = np.zeros(n_members + 1)
        self._out_e = np.zeros(n_members + 1)
        self._members = self._out[:n_members]

    def reset(self) -> None:
        """Forget the history: the next `span - 1` steps return NaN."""
        self._xbuf.fill(0.0)
        self._xbuf[:, self._n_feat] = 1.0
        self._ebuf.fill(0.0)
        self._pos = self._taps - 2   # the newest row (the next step writes the buffer's first full window)
        self._epos = max(self._q, 1) - 1
        self._count = 0
        self._values = []
        self.last_spread_rad = math.nan

    @property
    def last_range_excess(self) -> float:
        """How far the last step's features lie outside their training range, in training standard
        deviations (0 inside, or without a stored range); computed when asked, not every tick."""
        if self._range is None or not self._values:
            return 0.0
        lo, hi, std = self._range
        v = np.asarray(self._values)
        return float(np.max(np.maximum(np.maximum(v - hi, lo - v), 0.0) / std))

    def _set_spread(self, mean: float) -> None:
        """Set `last_spread_rad`, the members' standard deviation about `mean` (population, as
        `ndarray.std`), from one dot product and no allocation."""
        members = self._members
        # var = E[m^2] - E[m]^2: the members agree to ~1e-2 rad on values of ~1e-1 rad, so the cancellation
        # costs ~1e-16 rad^2, far below any spread that matters
        var = float(np.dot(members, members)) * self._mean_weights[0] - mean * mean
        self.last_spread_rad = math.sqrt(var) if var > 0.0 else 0.0

    def step(self, row: Mapping[str, float]) -> float:
        """Push this tick's row; return the predicted e(t + horizon) in rad, NaN until the taps are full."""
        xbuf = self._xbuf
        pos = self._pos + 1
        if pos == len(xbuf):
            keep = self._taps - 1
            xbuf[:keep] = xbuf[pos - keep:]
            pos = keep
        self._pos = pos
        values = self._get_values(row)
        self._values = values = [values] if self._n_feat == 1 else values
        xbuf[pos, :self._n_feat] = values
        if self._q:
            epos = self._epos + 1
            if epos == self._q:
                epos = 0
            self._epos = epos
            err = row[NOMINAL] - row[MEASURED]
            self._ebuf[epos] = err
            self._ebuf[epos + self._q] = err
        self._count += 1
        if self._count < self._span:
            return math.nan
        if self._arch == "lstm":
            return self._step_lstm(self._xwin[pos])
        if self._linear:
            out = np.dot(self._xflat[pos], self._lin_x, self._out)
            if self._q:
                out += np.dot(self._ewin[self._epos], self._lin_e, self._out_e)
            mean = float(out[-1])
            if self._with_spread:
                self._set_spread(mean)
            return mean
        # positional `out` arguments: keyword parsing costs as much as the arithmetic at these sizes
        dot, tanh = np.dot, np.tanh
        h1 = dot(self._xflat[pos], self._w1x, self._h1_act)
        if self._q:
            h1 += dot(self._ewin[self._epos], self._w1e, self._h1e)
        tanh(h1, h1)
        tanh(dot(self._h1, self._w2, self._h2_act), self._h2_act)
        out = dot(self._h2, self._w3, self._out)
        mean = float(out[-1])
        if self._with_spread:
            self._set_spread(mean)
        return mean

    def _step_lstm(self, window: np.ndarray) -> float:
        xn = np.multiply(window, self._scale, out=self._xnorm)
        xn -= self._offset
        xp = np.dot(xn, self._w_ih, out=self._xproj)
        xp += self._b
        n_members = self._h.shape[0]
        self._h.fill(0.0)
        self._c.fill(0.0)
        hid = LSTM_HIDDEN
        for j in range(self._taps):
            gates = np.matmul(self._h, self._w_hh, out=self._gates)[:, 0]
            gates += xp[j].reshape(n_members, 4 * hid)
            s = _sigmoid(gates, out=self._sig)
            g = np.tanh(gates[:, 2 * hid:3 * hid])
            self._c *= s[:, hid:2 * hid]
            self._c += s[:, :hid] * g
            self._h[:, 0] = s[:, 3 * hid:] * np.tanh(self._c)
        np.sum(self._h[:, 0] * self._w_out, axis=1, out=self._members)
        self._members += self._b_out
        mean = float(np.dot(self._members, self._mean_weights))
        if self._with_spread:
            self._set_spread(mean)
        return mean


def load_predictor(path: str | Path) -> OnlinePredictor:
    """Load and validate a model directory as an OnlinePredictor (SimcarError on any problem)."""
    return OnlinePredictor(load_artifact(path))
