"""What a network is, without torch: architecture names, sizes, parameter shapes.

Input layout (shared by training and the NumPy predictor): the MLPs (TDNN, BP,
NARX) read the standardised feature window flattened tap-major
(`[x(t-m+1)_1 .. x(t-m+1)_F, ..., x(t)_1 .. x(t)_F]`), NARX then the q past
standardised errors oldest first. The LSTM reads the window as a sequence of
m steps and outputs from its last hidden state. Outputs are standardised
targets; every parameter has a leading ensemble-member axis when stored.
"""
from __future__ import annotations

from dataclasses import dataclass

from simcar.errors import SimcarError

ARCHS: tuple[str, ...] = ("tdnn", "bp", "narx", "lstm", "linear", "arx")
LINEAR_ARCHS: tuple[str, ...] = ("linear", "arx")
"""Ridge regressions on the flat rows: "linear" the TDNN's inputs (feature taps), "arx" the NARX's (feature
taps and past errors: an ARX model)."""
ERROR_FEEDBACK_ARCHS: tuple[str, ...] = ("narx", "arx")
"""Architectures fed back as many past errors as feature taps."""
MLP_HIDDEN: tuple[int, int] = (8, 6)
"""Two tanh hidden layers of 8 and 6 units (paper, section II.B)."""
LSTM_HIDDEN = 150
"""One LSTM layer of 150 units (paper, section IV.A)."""
DEFAULT_TAPS: dict[str, int] = {"tdnn": 10, "bp": 1, "narx": 10, "lstm": 10, "linear": 10, "arx": 10}
"""Tapped delay length in ticks (0.5 s at 20 Hz; BP sees the current inputs only)."""


@dataclass(frozen=True)
class NetSpec:
    """One architecture with its input sizes."""

    arch: str
    n_features: int
    taps: int
    error_taps: int = 0

    @staticmethod
    def make(arch: str, n_features: int, taps: int | None = None) -> "NetSpec":
        """Validate the architecture and taps; NARX feeds back as many past errors as feature taps."""
        if arch not in ARCHS:
            raise SimcarError(f"unknown architecture {arch!r}; choose one of {', '.join(ARCHS)}")
        taps = DEFAULT_TAPS[arch] if taps is None else int(taps)
        if taps < 1:
            raise SimcarError(f"--taps {taps} must be at least 1")
        if arch == "bp" and taps != 1:
            raise SimcarError("bp uses the current inputs only; leave out --taps or use --arch tdnn")
        if n_features < 1:
            raise SimcarError("no features selected; pass --features NAME... or a preset (paper, default)")
        return NetSpec(arch, n_features, taps, taps if arch in ERROR_FEEDBACK_ARCHS else 0)

    @property
    def linear(self) -> bool:
        """A ridge regression (no hidden layer, fitted in closed form, one member)."""
        return self.arch in LINEAR_ARCHS

    @property
    def span(self) -> int:
        """Rows of history a prediction needs (current row included)."""
        return max(self.taps, self.error_taps)

    @property
    def mlp_inputs(self) -> int:
        return self.taps * self.n_features + self.error_taps

    def param_shapes(self) -> dict[str, tuple[int, ...]]:
        """Shapes of one member's parameters, in a fixed order."""
        if self.arch == "lstm":
            h = LSTM_HIDDEN
            return {"w_ih": (self.n_features, 4 * h), "w_hh": (h, 4 * h), "b": (4 * h,),
                    "w_out": (h, 1), "b_out": (1,)}
        if self.linear:
            return {"w": (self.mlp_inputs, 1), "b": (1,)}
        h1, h2 = MLP_HIDDEN
        return {"w1": (self.mlp_inputs, h1), "b1": (h1,), "w2": (h1, h2), "b2": (h2,), "w3": (h2, 1), "b3": (1,)}

    def to_dict(self) -> dict:
        return {"arch": self.arch, "n_features": self.n_features, "taps": self.taps, "error_taps": self.error_taps}
