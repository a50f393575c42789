"""Files written by temporary name and rename, so that a crash or an error never leaves half a file
and never loses the one that was there."""
from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Callable

from simcar.errors import SimcarError


def _discard(tmp: Path) -> None:
    """Remove a temporary file if it is there; never raise (the caller is already failing)."""
    with contextlib.suppress(OSError):
        tmp.unlink()


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Call `write(tmp)` on a temporary file beside `path`, then rename it to `path`.

    Any failure leaves `path` as it was and no temporary file behind (SimcarError on OSError).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SimcarError(f"cannot create folder {path.parent} ({exc.strerror}); choose a writable output") from None
    tmp = path.parent / f".{path.name}.{os.getpid()}.tmp"
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        _discard(tmp)
        raise SimcarError(f"cannot write {path} ({exc.strerror}); choose a writable output") from None
    except BaseException:
        _discard(tmp)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write a text file by temporary file and rename."""
    return atomic_write(path, lambda tmp: tmp.write_text(text))
