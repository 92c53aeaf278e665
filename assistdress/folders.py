"""Output folders named after what made them and when, never one another run is using."""

from __future__ import annotations

import time
from pathlib import Path


def new_folder(parent: str | Path, stem: str) -> Path:
    """Create and return ``parent/stem-YYYYmmdd-HHMMSS``, or ``...-2``, ``...-3`` when a
    folder of that name exists (two runs started in the same second: each gets its own,
    where they used to write into one). ``mkdir`` without ``exist_ok`` makes the choice
    safe between processes."""
    parent = Path(parent)
    parent.mkdir(parents=True, exist_ok=True)
    base = f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    for n in range(1, 1000):
        folder = parent / (base if n == 1 else f"{base}-{n}")
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        return folder
    raise FileExistsError(f"{parent}: {base} and 998 numbered folders after it all exist")
