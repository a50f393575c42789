"""torch, which only training needs: the base install drives, renders and compensates without it."""
from __future__ import annotations

from types import ModuleType

from simcar.errors import SimcarError


def import_torch() -> ModuleType:
    """The torch module, or a one-line SimcarError naming the `train` extra."""
    try:
        import torch
    except ModuleNotFoundError:
        raise SimcarError("training needs torch, the 'train' extra: pip install 'simcar[train]' "
                          "(for the CPU build add --extra-index-url https://download.pytorch.org/whl/cpu)") from None
    return torch
