"""Readers of tracking and detection datasets into one sequence type.

Layouts (each reader validates what it reads and raises :class:`DatasetError` naming
the file):

- GOT-10k (also what ``follow sim export-dataset`` writes): ``ROOT/[list.txt]``,
  ``ROOT/<seq>/00000001.jpg ...``, ``groundtruth.txt`` (x,y,w,h per frame), optional
  ``absence.label`` (1 = target absent);
- OTB / UAV123 / DTB70 style: ``ROOT/<seq>/img/*.jpg`` with ``groundtruth.txt`` or
  ``groundtruth_rect.txt`` (comma, tab or space separated; NaN rows are invalid);
- LaSOT: ``ROOT/<class>/<class>-<n>/img/*.jpg``, ``groundtruth.txt``, optional
  ``full_occlusion.txt`` / ``out_of_view.txt`` (one comma-separated line of 0/1);
- COCO-style detection json: every annotation becomes a one-frame sequence;
- crop511 (pysot's pre-cropped form): ``ROOT/<seq>/img/*.jpg`` of 511 x 511 crops centred
  on the target, ``groundtruth.txt`` in crop pixels; read as OTB, size checked, with a
  name filter so that a validation split can be held out.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from tracker.train.errors import DatasetError

__all__ = [
    "IMAGE_SUFFIXES",
    "VideoSequence",
    "find_sequence_dirs",
    "read_box_file",
    "read_coco",
    "read_crop511",
    "read_got10k",
    "read_lasot",
    "read_otb",
    "read_otb_sequence",
]

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")


@dataclass(frozen=True)
class VideoSequence:
    """Frames of one target: image paths, boxes ``(N, 4)`` x,y,w,h px, valid mask ``(N,)``."""

    name: str
    frame_paths: tuple[Path, ...]
    boxes_xywh_px: np.ndarray
    valid: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.frame_paths)
        if self.boxes_xywh_px.shape != (n, 4) or self.valid.shape != (n,):
            raise DatasetError(
                f"{self.name}: {n} frames but boxes {self.boxes_xywh_px.shape} and "
                f"valid {self.valid.shape}"
            )

    def __len__(self) -> int:
        return len(self.frame_paths)

    @property
    def valid_indices(self) -> np.ndarray:
        """Indices of the frames whose box may be used."""
        return np.flatnonzero(self.valid)


def _images_in(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)


def read_box_file(path: Path) -> np.ndarray:
    """Boxes ``(N, 4)`` from a text file of ``x,y,w,h`` rows (comma, tab or space); NaN kept."""
    rows: list[list[float]] = []
    try:
        text = path.read_text()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read ({exc})") from exc
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        parts = [p for p in re.split(r"[,\s]+", line.strip()) if p]
        try:
            values = [float(p) for p in parts]
        except ValueError as exc:
            raise DatasetError(f"{path}:{number}: not a number in {line!r}") from exc
        if len(values) != 4:
            raise DatasetError(f"{path}:{number}: expected 4 values x,y,w,h, got {len(values)}")
        rows.append(values)
    return np.asarray(rows, dtype=np.float64).reshape(-1, 4)


def _box_valid(boxes: np.ndarray) -> np.ndarray:
    finite = np.isfinite(boxes).all(axis=1)
    with np.errstate(invalid="ignore"):
        return finite & (boxes[:, 2] > 0) & (boxes[:, 3] > 0)


def _flags(path: Path, n: int) -> np.ndarray:
    """0/1 flags per frame from a file with one value per line or comma-separated."""
    values = [v for v in re.split(r"[,\s]+", path.read_text().strip()) if v]
    try:
        flags = np.asarray([int(float(v)) for v in values], dtype=bool)
    except ValueError as exc:
        raise DatasetError(f"{path}: flags must be 0 or 1") from exc
    if flags.shape != (n,):
        raise DatasetError(f"{path}: {flags.size} flags for {n} frames")
    return flags


def _sequence(name: str, frames: list[Path], boxes: np.ndarray, gt_path: Path) -> VideoSequence:
    if len(frames) != len(boxes):
        raise DatasetError(f"{gt_path}: {len(boxes)} boxes for {len(frames)} frames")
    if not frames:
        raise DatasetError(f"{gt_path.parent}: no frames")
    return VideoSequence(name, tuple(frames), boxes, _box_valid(boxes))


def read_otb_sequence(folder: Path) -> VideoSequence:
    """One ``img/`` + ``groundtruth.txt`` (or ``groundtruth_rect.txt``) sequence."""
    folder = Path(folder)
    gt_path = folder / "groundtruth.txt"
    if not gt_path.is_file():
        gt_path = folder / "groundtruth_rect.txt"
    img_dir = folder / "img"
    if not gt_path.is_file() or not img_dir.is_dir():
        raise DatasetError(f"{folder}: expected img/ and groundtruth.txt")
    boxes = read_box_file(gt_path)
    frames = _images_in(img_dir)
    # Benchmarks sometimes ship more frames than boxes (sub-ranges): keep the annotated ones.
    if len(frames) > len(boxes) > 0:
        frames = frames[: len(boxes)]
    return _sequence(folder.name, frames, boxes, gt_path)


def find_sequence_dirs(root: Path) -> list[Path]:
    """Sequence folders: ``root`` itself, its children, or their children, sorted by name."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"{root}: not a directory")
    if _is_otb(root) or _is_got(root):
        return [root]
    found: list[Path] = []
    for child in sorted(p for p in root.iterdir() if p.is_dir()):
        if _is_otb(child) or _is_got(child):
            found.append(child)
        else:  # one level of grouping, e.g. one export folder per scenario
            found.extend(
                sorted(p for p in child.iterdir() if p.is_dir() and (_is_otb(p) or _is_got(p)))
            )
    return found


def _is_otb(p: Path) -> bool:
    has_gt = (p / "groundtruth.txt").is_file() or (p / "groundtruth_rect.txt").is_file()
    return (p / "img").is_dir() and has_gt


def _is_got(p: Path) -> bool:
    return (p / "groundtruth.txt").is_file() and not (p / "img").is_dir()


def read_otb(root: Path) -> list[VideoSequence]:
    """Every OTB-style sequence under ``root`` (or ``root`` itself)."""
    dirs = [d for d in find_sequence_dirs(root) if _is_otb(d)]
    if not dirs:
        raise DatasetError(f"{root}: no img/ + groundtruth.txt sequences")
    return [read_otb_sequence(d) for d in dirs]


def read_got10k_sequence(folder: Path) -> VideoSequence:
    """One GOT-10k sequence folder (frames beside ``groundtruth.txt``)."""
    gt_path = folder / "groundtruth.txt"
    boxes = read_box_file(gt_path)
    seq = _sequence(folder.name, _images_in(folder), boxes, gt_path)
    absence = folder / "absence.label"
    if absence.is_file():
        seq = VideoSequence(
            seq.name, seq.frame_paths, boxes, seq.valid & ~_flags(absence, len(seq))
        )
    return seq


def read_got10k(root: Path) -> list[VideoSequence]:
    """A GOT-10k split folder: ``list.txt`` names the sequences, else every sub-folder."""
    root = Path(root)
    listing = root / "list.txt"
    if listing.is_file():
        dirs = [root / n.strip() for n in listing.read_text().splitlines() if n.strip()]
    else:
        dirs = [d for d in find_sequence_dirs(root) if _is_got(d)]
    if not dirs:
        raise DatasetError(f"{root}: no GOT-10k sequences (folders with groundtruth.txt)")
    return [read_got10k_sequence(d) for d in dirs]


def read_lasot(root: Path) -> list[VideoSequence]:
    """LaSOT: ``root/<class>/<class>-<n>/``; occluded and out-of-view frames are invalid."""
    root = Path(root)
    dirs = sorted(p for c in root.iterdir() if c.is_dir() for p in c.iterdir() if _is_otb(p))
    if not dirs:
        raise DatasetError(f"{root}: no LaSOT sequences (<class>/<class>-<n>/img)")
    out = []
    for d in dirs:
        seq = read_otb_sequence(d)
        valid = seq.valid.copy()
        for flag_file in ("full_occlusion.txt", "out_of_view.txt"):
            if (d / flag_file).is_file():
                valid &= ~_flags(d / flag_file, len(seq))
        out.append(VideoSequence(seq.name, seq.frame_paths, seq.boxes_xywh_px, valid))
    return out


def read_coco(
    annotation_json: Path, image_dir: Path, min_size_px: float = 8.0
) -> list[VideoSequence]:
    """One single-frame sequence per non-crowd annotation of a COCO-style json."""
    annotation_json, image_dir = Path(annotation_json), Path(image_dir)
    try:
        data = json.loads(annotation_json.read_text())
        images = {int(im["id"]): im["file_name"] for im in data["images"]}
        annotations = data["annotations"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DatasetError(f"{annotation_json}: not a COCO detection file ({exc})") from exc
    out: list[VideoSequence] = []
    for ann in annotations:
        try:
            if ann.get("iscrowd", 0):
                continue
            x, y, w, h = (float(v) for v in ann["bbox"])
            file_name = images[int(ann["image_id"])]
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"{annotation_json}: bad annotation {ann!r:.80}") from exc
        if not all(math.isfinite(v) for v in (x, y, w, h)) or min(w, h) < min_size_px:
            continue
        box = np.asarray([[x, y, w, h]], dtype=np.float64)
        name = f"{Path(file_name).stem}#{ann.get('id', len(out))}"
        out.append(VideoSequence(name, (image_dir / file_name,), box, np.ones(1, dtype=bool)))
    if not out:
        raise DatasetError(f"{annotation_json}: no usable annotations")
    return out


CROP511_SIZE_PX = 511


def read_crop511(
    root: Path, include: tuple[str, ...] = (), exclude: tuple[str, ...] = ()
) -> list[VideoSequence]:
    """The crop511 sequences under ``root``: only ``include`` (all when empty), never ``exclude``.

    A name in ``include`` or ``exclude`` that is not a sequence there is an error, so a
    typo cannot silently train on a validation sequence.
    """
    dirs = {d.name: d for d in find_sequence_dirs(root) if _is_otb(d)}
    if not dirs:
        raise DatasetError(f"{root}: no crop511 sequences (<seq>/img + groundtruth.txt)")
    unknown = sorted((set(include) | set(exclude)) - set(dirs))
    if unknown:
        raise DatasetError(f"{root}: no sequence named {unknown[0]!r}")
    names = [n for n in sorted(dirs) if (not include or n in include) and n not in exclude]
    if not names:
        raise DatasetError(f"{root}: every crop511 sequence is excluded")
    out = []
    for name in names:
        seq = read_otb_sequence(dirs[name])
        first = seq.frame_paths[0]
        image = cv2.imread(str(first), cv2.IMREAD_COLOR)
        if image is None:
            raise DatasetError(f"{first}: cannot read image")
        if image.shape[:2] != (CROP511_SIZE_PX, CROP511_SIZE_PX):
            raise DatasetError(
                f"{first}: a crop511 frame is {CROP511_SIZE_PX}x{CROP511_SIZE_PX}, "
                f"got {image.shape[1]}x{image.shape[0]}"
            )
        out.append(seq)
    return out
