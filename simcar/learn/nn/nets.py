"""The networks in torch, as an ensemble: every parameter carries a leading member
axis E, and one forward pass runs all members with batched matmuls.

TDNN: tapped inputs -> tanh 8 -> tanh 6 -> linear. BP: the same MLP on the
current inputs. NARX: the same MLP on tapped inputs plus past errors (series-
parallel, i.e. trained open loop on measured errors). LSTM: 150 units over the
tap window, linear output from the last hidden state. Layouts: `simcar.learn.nn.spec`.

Training packs an MLP ensemble that reads one shared batch (`PackedMlp`): the
members' first layers side by side in one wide matrix, the second and third
layers block-diagonal, so every layer is one matmul over all members, and the
whole ensemble is one flat parameter vector for Adam.
"""
from __future__ import annotations

import math


from simcar.learn.nn.spec import LSTM_HIDDEN, NetSpec
from simcar.learn.nn.torch_import import import_torch

torch = import_torch()

DTYPES: dict[str, torch.dtype] = {"tdnn": torch.float32, "bp": torch.float32, "narx": torch.float32,
                                   "lstm": torch.float32, "linear": torch.float64, "arx": torch.float64}
"""Training precision. float32: the MLPs' ensemble step costs 0.6x float64's here (2-core AMD EPYC) at
the same held-out CC / CE to 1e-4; weights are stored and run as float64."""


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
    n_members = params["b_out" if spec.arch == "lstm" else "b" if spec.linear else "b3"].shape[0]
    if inp.dim() == (3 if spec.arch == "lstm" else 2):
        inp = inp.expand(n_members, *inp.shape)
    if spec.arch == "lstm":
        return _lstm(params, inp)
    if spec.linear:   # fitted in closed form (train.fit_ridge); here for parity checks
        return torch.baddbmm(params["b"].unsqueeze(1), inp, params["w"]).squeeze(-1)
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


class PackedMlp:
    """An MLP ensemble of E members packed for training on a batch all members share.

    theta = [W1 (I, E*h1), b1 (E*h1), W2 (E*h1, E*h2), b2 (E*h2), W3 (E*h2, E), b3 (E)]; W2 and W3
    are block-diagonal (member e's block at rows e*h1.., columns e*h2..), their off-block entries
    held at 0 by masks, so member e's output column depends on its own parameters only and its
    gradient is its own. Adam is elementwise, so one Adam on theta is E independent Adams.
    """

    def __init__(self, params: dict[str, torch.Tensor]) -> None:
        self.n_members, self.n_inputs, self.h1 = params["w1"].shape
        self.h2 = params["w2"].shape[2]
        ones = {k: torch.ones_like(params[k]) for k in ("w2", "w3")}
        self.masks = {k: torch.block_diag(*ones[k]) for k in ones}
        pieces = self._pieces(params)
        self.shapes = [p.shape for p in pieces]
        sizes = [p.numel() for p in pieces]
        self.offsets = [sum(sizes[:i]) for i in range(len(sizes) + 1)]
        self.theta = torch.cat([p.reshape(-1) for p in pieces])

    def _pieces(self, params: dict[str, torch.Tensor]) -> list[torch.Tensor]:
        n, i, h1 = self.n_members, self.n_inputs, self.h1
        return [params["w1"].permute(1, 0, 2).reshape(i, n * h1), params["b1"].reshape(-1),
                torch.block_diag(*params["w2"]), params["b2"].reshape(-1),
                torch.block_diag(*params["w3"]), params["b3"].reshape(-1)]

    def _views(self, theta: torch.Tensor) -> list[torch.Tensor]:
        return [theta[a:b].view(shape) for a, b, shape in zip(self.offsets, self.offsets[1:], self.shapes)]

    def forward(self, theta: torch.Tensor, inp: torch.Tensor) -> torch.Tensor:
        """Standardised predictions (B, E) from shared prepared inputs (B, I)."""
        w1, b1, w2, b2, w3, b3 = self._views(theta)
        h = torch.tanh(torch.addmm(b1, inp, w1))
        h = torch.tanh(torch.addmm(b2, h, w2))
        return torch.addmm(b3, h, w3)

    def loss_and_grad(self, theta: torch.Tensor, inp: torch.Tensor, target: torch.Tensor,
                      grad: torch.Tensor) -> float:
        """The summed members' 1/2 MSE on a batch (inputs (B, I), standardised targets (B,)), its gradient
        with respect to theta written into `grad` (theta's shape), by hand: backpropagation through
        the three layers in a dozen matmuls, without autograd's per-op bookkeeping (the step of a
        small batch is that bookkeeping). The off-block gradient entries are zeroed, so they stay 0."""
        w1, b1, w2, b2, w3, b3 = self._views(theta)
        g1, gb1, g2, gb2, g3, gb3 = self._views(grad)
        h1 = torch.tanh(torch.addmm(b1, inp, w1))
        h2 = torch.tanh(torch.addmm(b2, h1, w2))
        residual = torch.addmm(b3, h2, w3).sub_(target[:, None])
        loss = 0.5 * float(residual.pow(2).sum()) / len(target)
        d3 = residual.div_(len(target))
        torch.mm(h2.T, d3, out=g3)
        g3.mul_(self.masks["w3"])
        torch.sum(d3, 0, out=gb3)
        d2 = torch.mm(d3, w3.T).mul_(1.0 - h2 * h2)
        torch.mm(h1.T, d2, out=g2)
        g2.mul_(self.masks["w2"])
        torch.sum(d2, 0, out=gb2)
        d1 = torch.mm(d2, w2.T).mul_(1.0 - h1 * h1)
        torch.mm(inp.T, d1, out=g1)
        torch.sum(d1, 0, out=gb1)
        return loss

    def unpack(self, theta: torch.Tensor) -> dict[str, torch.Tensor]:
        """Member-major parameters (E, ...) as `init_ensemble` lays them out, copied out of theta."""
        n, h1, h2 = self.n_members, self.h1, self.h2
        w1, b1, w2, b2, w3, b3 = (v.detach() for v in self._views(theta))
        members = torch.arange(n)
        return {"w1": w1.reshape(self.n_inputs, n, h1).permute(1, 0, 2).clone(), "b1": b1.reshape(n, h1).clone(),
                "w2": w2.reshape(n, h1, n, h2)[members, :, members, :].clone(), "b2": b2.reshape(n, h2).clone(),
                "w3": w3.reshape(n, h2, n, 1)[members, :, members, :].clone(), "b3": b3.reshape(n, 1).clone()}
