"""A tiny synthetic GOT-10k-style dataset written to a temporary folder."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def write_synthetic_got10k(root: Path, sequences: int = 2, frames: int = 4, seed: int = 0) -> Path:
    """Textured frames with a moving coloured box; returns ``root``."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    names = []
    for s in range(sequences):
        folder = root / f"SYN_{s:03d}"
        folder.mkdir()
        names.append(folder.name)
        background = rng.integers(0, 255, (30, 40, 3), dtype=np.uint8)
        background = cv2.resize(background, (200, 150), interpolation=cv2.INTER_LINEAR)
        colour = tuple(int(c) for c in rng.integers(0, 255, 3))
        rows = []
        for f in range(frames):
            img = background.copy()
            x, y = 60 + 6 * f + 10 * s, 50 + 3 * f
            w, h = 30 + s * 4, 24
            cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), colour, -1)
            cv2.imwrite(str(folder / f"{f + 1:08d}.jpg"), img)
            rows.append(f"{x},{y},{w},{h}")
        (folder / "groundtruth.txt").write_text("\n".join(rows) + "\n")
    (root / "list.txt").write_text("\n".join(names) + "\n")
    return root
