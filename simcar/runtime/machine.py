"""What a result's last bits depend on besides seed and config: the CPU and the numeric libraries.

simcar's contract (README, Reproducibility): the same seed and config give bit-identical logs,
models and JSON on one machine, whatever the worker count or backend; across machines, the
uncompensated runs (tracks and road meshes avoid NumPy's per-CPU kernels:
`simcar.plant.portable_math`) are bit-identical on x86-64 CPUs, and everything that passes
through NumPy's or torch's per-CPU matrix kernels (the learned compensator in the loop,
training) agrees within stated tolerances. `signature()` is recorded in every trained model
(`training.machine`) so a check can tell which of the two promises applies.
"""
from __future__ import annotations

import platform
from pathlib import Path
from typing import Any


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo where there is one), else platform.processor()."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def signature() -> dict[str, Any]:
    """CPU model, architecture, the SIMD levels NumPy dispatches to, and library versions."""
    import numpy as np
    from numpy._core._multiarray_umath import __cpu_features__ as features   # what NumPy found and uses
    out: dict[str, Any] = {"cpu": cpu_model(), "arch": platform.machine(), "numpy": np.__version__,
                           "numpy_simd": sorted(k for k, on in features.items() if on)}
    try:
        import torch
        out["torch"] = torch.__version__
        out["torch_cpu_capability"] = torch.backends.cpu.get_cpu_capability()
    except ImportError:
        pass
    return out


def same_numerics(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """True when two signatures would give the same bits from the same inputs."""
    keys = ("cpu", "arch", "numpy", "numpy_simd", "torch", "torch_cpu_capability")
    return all(a.get(k) == b.get(k) for k in keys)
