"""The networks in torch, as an ensemble: every parameter carries a leading member
axis E, and one forward pass runs all members with batched matmuls.

TDNN: tapped inputs -> tanh 8 -> tanh 6 -> linear. BP: the same MLP on the
current inputs. NARX: the same MLP on tapped inputs plus past errors (series-
parallel, i.e. trained open loop on measured errors). LSTM: 150 units over the
tap window, linear output from the last hidden state. Layouts: `simcar.learn.nn.spec`.
"""
from __future__ import annotations

import math


from simcar.learn.nn.spec import LSTM_HIDDEN, NetSpec
from simcar.learn.nn.torch_import import import_torch

torch = import_torch()

DTYPES: dict[str, torch.dtype] = {"tdnn": torch.float64, "bp": torch.float64, "narx": torch.float64,
                                   "lstm": torch.float32}
"""Training precision: float64 costs nothing at the MLPs' size and keeps members trained alone and
together equal to rounding; the LSTM's matmuls are 50x larger, so it trains in float32."""


def init_member(spec: NetSpec, generator: torch.Generator) -> dict[str, torch.Tensor]:
    """One member's parameters, uniform in +-1/sqrt(fan_in) (torch.nn.Linear/LSTM defaults)."""
    shapes = spec.param_shapes()
    params = {}
    for name, shape in shapes.items():
        fan_in = LSTM_HIDDEN if spec.arch == "lstm" else shapes["w" + name[1:]][0]
        bound = 1.0 / math.sqrt(fan_in)
        params[name] = (torch.rand(shape, generator=generator, dtype=DTYPES[spec.arch]) * 2 - 1) * bound
    return params


def init_ensemble(spec: NetSpec, generators: list[torch.Generator]) -> dict[str, torch.Tensor]:
    """Stack members initialised from their own generators: member i of N equals a lone member."""
    members = [init_member(spec, g) for g in generators]
    return {name: torch.stack([m[name] for m in members]) for name in members[0]}


def prepare(spec: NetSpec, x: torch.Tensor, e_past: torch.Tensor) -> torch.Tensor:
    """Network input from windows (N, taps, F) and past errors (N, q): MLPs get flat rows
    (N, taps*F + q, tap-major, errors last), the LSTM the windows themselves."""
    if spec.arch == "lstm":
        return x
    flat = x.flatten(-2)
    return torch.cat([flat, e_past], dim=-1) if e_past.shape[-1] else flat


def forward(spec: NetSpec, params: dict[str, torch.Tensor], inp: torch.Tensor) -> torch.Tensor:
    """Standardised predictions (E, B) from prepared inputs, per member (E, B, ...) or shared (B, ...)."""
    n_members = params["b_out" if spec.arch == "lstm" else "b3"].shape[0]
    if inp.dim() == (3 if spec.arch == "lstm" else 2):
        inp = inp.expand(n_members, *inp.shape)
    if spec.arch == "lstm":
        return _lstm(params, inp)
    h = torch.tanh(torch.baddbmm(params["b1"].unsqueeze(1), inp, params["w1"]))
    h = torch.tanh(torch.baddbmm(params["b2"].unsqueeze(1), h, params["w2"]))
    return torch.baddbmm(params["b3"].unsqueeze(1), h, params["w3"]).squeeze(-1)


def _lstm(params: dict[str, torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """x: (E, B, taps, F); zero initial state; output from the last hidden state."""
    n_members, batch, taps, _ = x.shape
    h = torch.zeros(n_members, batch, LSTM_HIDDEN, dtype=x.dtype)
    c = torch.zeros_like(h)
    x_proj = torch.matmul(x, params["w_ih"].unsqueeze(1)) + params["b"].unsqueeze(1).unsqueeze(1)
    for j in range(taps):
        gates = x_proj[:, :, j] + torch.bmm(h, params["w_hh"])
        i, f, g, o = gates.chunk(4, dim=-1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
        h = torch.sigmoid(o) * torch.tanh(c)
    return torch.baddbmm(params["b_out"].unsqueeze(1), h, params["w_out"]).squeeze(-1)
