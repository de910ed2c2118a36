"""``follow track``: run the SiamAPN tracker over a video file or an image folder.

Writes ``track.mp4`` (frames with the box drawn; red when lost) and ``track.csv`` (one row
per frame: frame, x, y, w, h, score, lost, ms) into ``--out``, and shows progress.
"""

from __future__ import annotations

import argparse
import csv
import logging
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")
DEMO_INIT_XYWH = (40.0, 60.0, 48.0, 40.0)


class TrackCliError(Exception):
    """A user error: bad source, box or weights; exits with status 2."""


def register(subparsers: Any) -> None:
    """Add the ``track`` subcommand."""
    p = subparsers.add_parser("track", help="track a target through a video or image folder")
    p.add_argument("source", nargs="?", help="video file or folder of images")
    p.add_argument("--init", help="first-frame box x,y,w,h in pixels")
    p.add_argument(
        "--weights",
        help="official SiamAPN or siamfollow checkpoint (default: the shipped "
        "weights/siamapn-mobile.pt; 'random' for untrained weights that track nothing)",
    )
    p.add_argument("--out", default="runs/track", help="output folder (default runs/track)")
    p.add_argument(
        "--precision",
        choices=("fp32", "bf16", "fp16", "auto"),
        default="auto",
        help="network precision (auto: bf16 on CPUs that support it, fp16 on CUDA)",
    )
    p.add_argument("--device", default="cpu", help="torch device (cpu, cuda, cuda:1)")
    p.add_argument("--lost-score", type=float, default=None, help="lost below this score")
    p.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    p.add_argument(
        "--demo",
        action="store_true",
        help="generate a short clip in --out and track it (no SOURCE needed)",
    )
    p.set_defaults(handler=_run)


def parse_box(text: str) -> tuple[float, float, float, float]:
    """Parse ``x,y,w,h``; raises :class:`TrackCliError` naming the problem."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError as exc:
        raise TrackCliError(f"--init {text!r}: expected four numbers x,y,w,h") from exc
    if len(values) != 4:
        raise TrackCliError(f"--init {text!r}: expected four numbers x,y,w,h")
    return values[0], values[1], values[2], values[3]


def write_demo_clip(path: Path, n_frames: int = 60, size_wh: tuple[int, int] = (320, 240)) -> None:
    """Write an MP4 of a textured patch drifting over a smooth background."""
    import cv2

    width, height = size_wh
    rng = np.random.default_rng(7)
    coarse = rng.integers(40, 200, (height // 20, width // 20, 3), dtype=np.uint8)
    background = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC)
    patch = rng.integers(0, 256, (40, 48, 3), dtype=np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 15.0, (width, height))
    if not writer.isOpened():
        raise TrackCliError(f"{path}: cannot open an MP4 writer")
    try:
        for k in range(n_frames):
            frame = background.copy()
            x = int(DEMO_INIT_XYWH[0] + 3 * k)
            y = int(DEMO_INIT_XYWH[1] + 20 * np.sin(k / 8.0))
            frame[y : y + 40, x : x + 48] = patch
            writer.write(frame)
    finally:
        writer.release()


def _frames(source: Path) -> tuple[Iterator[np.ndarray], int | None, float]:
    """Iterate BGR frames of a video or image folder; also the frame count and fps."""
    import cv2

    if source.is_dir():
        files = sorted(f for f in source.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise TrackCliError(f"{source}: no images ({', '.join(IMAGE_SUFFIXES)})")

        def read_images() -> Iterator[np.ndarray]:
            for f in files:
                image = cv2.imread(str(f), cv2.IMREAD_COLOR)
                if image is None:
                    raise TrackCliError(f"{f}: cannot decode image")
                yield image

        return read_images(), len(files), 30.0
    if not source.is_file():
        raise TrackCliError(f"{source}: no such video file or folder")
    capture = cv2.VideoCapture(str(source))
    if not capture.isOpened():
        raise TrackCliError(f"{source}: cannot open as a video")
    count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) or None
    fps = float(capture.get(cv2.CAP_PROP_FPS)) or 30.0

    def read_video() -> Iterator[np.ndarray]:
        try:
            while True:
                ok, frame = capture.read()
                if not ok:
                    return
                yield frame
        finally:
            capture.release()

    return read_video(), count, fps


def _draw(frame: np.ndarray, box: tuple[float, ...], score: float, lost: bool) -> np.ndarray:
    import cv2

    out = frame.copy()
    x, y, w, h = (round(v) for v in box)
    colour = (0, 0, 255) if lost else (0, 255, 0)
    cv2.rectangle(out, (x, y), (x + w, y + h), colour, 2)
    label = "init" if np.isnan(score) else f"{score:.3f}{' LOST' if lost else ''}"
    cv2.putText(out, label, (x, max(12, y - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1)
    return out


def _build_tracker(args: argparse.Namespace) -> Any:
    from tracker import CheckpointError, SiamAPNTracker, TrackerConfig
    from tracker.weights import RANDOM_WEIGHTS, load_weights, resolve_weights

    try:
        path = resolve_weights(args.weights)
        model = load_weights(args.weights)
    except CheckpointError as exc:
        raise TrackCliError(str(exc)) from exc
    if args.weights == RANDOM_WEIGHTS:
        log.warning("--weights random: untrained SiamAPN weights (they track nothing)")
    else:
        log.info("SiamAPN weights: %s", path)
    overrides: dict[str, Any] = {"precision": args.precision}
    if args.lost_score is not None:
        overrides["lost_score_threshold"] = args.lost_score
    try:
        return SiamAPNTracker(model, TrackerConfig.for_model(model, **overrides), args.device)
    except (ValueError, RuntimeError) as exc:
        raise TrackCliError(f"cannot set up the tracker: {exc}") from exc


def run_track(args: argparse.Namespace) -> Path:
    """Track and write outputs; returns the output folder. Raises TrackCliError."""
    import cv2

    out_dir = Path(args.out)
    if args.demo:
        source = out_dir / "demo_clip.mp4"
        write_demo_clip(source)
        box = parse_box(args.init) if args.init else DEMO_INIT_XYWH
    else:
        if not args.source or not args.init:
            raise TrackCliError("give SOURCE and --init x,y,w,h (or --demo)")
        source, box = Path(args.source), parse_box(args.init)
    frames, total, fps = _frames(source)
    if args.max_frames is not None:
        total = min(total or args.max_frames, args.max_frames)
    tracker = _build_tracker(args)
    out_dir.mkdir(parents=True, exist_ok=True)
    writer = None
    rows = 0
    started = last_report = time.monotonic()
    with (out_dir / "track.csv").open("w", newline="") as csv_file:
        table = csv.writer(csv_file)
        table.writerow(["frame", "x", "y", "w", "h", "score", "lost", "ms"])
        for index, frame in enumerate(frames):
            if args.max_frames is not None and index >= args.max_frames:
                break
            t0 = time.perf_counter()
            if index == 0:
                try:
                    tracker.init(frame, box)
                except ValueError as exc:
                    raise TrackCliError(f"--init {args.init}: {exc}") from exc
                result_box, score, lost = box, float("nan"), False
            else:
                result = tracker.update(frame)
                result_box, score, lost = result.box_xywh, result.score, result.lost
            ms = (time.perf_counter() - t0) * 1000.0
            table.writerow(
                [index, *(f"{v:.2f}" for v in result_box), f"{score:.5f}", int(lost), f"{ms:.2f}"]
            )
            if writer is None:
                height, width = frame.shape[:2]
                fourcc = cv2.VideoWriter.fourcc(*"mp4v")
                writer = cv2.VideoWriter(str(out_dir / "track.mp4"), fourcc, fps, (width, height))
                if not writer.isOpened():
                    raise TrackCliError(f"{out_dir / 'track.mp4'}: cannot open an MP4 writer")
            writer.write(_draw(frame, result_box, score, lost))
            rows += 1
            now = time.monotonic()
            if now - last_report >= 1.0 or (total is not None and rows == total):
                last_report = now
                of = f"/{total}" if total else ""
                rate = rows / max(now - started, 1e-9)
                end = "" if sys.stderr.isatty() else "\n"
                start = "\r" if sys.stderr.isatty() else ""
                message = f"{start}frame {rows}{of}  {rate:5.1f} fps"
                print(message, end=end, file=sys.stderr, flush=True)
    if writer is not None:
        writer.release()
    if sys.stderr.isatty():
        print(file=sys.stderr)
    if rows == 0:
        raise TrackCliError(f"{source}: no frames could be read")
    print(f"tracked {rows} frames -> {out_dir / 'track.mp4'}, {out_dir / 'track.csv'}")
    return out_dir


def _run(args: argparse.Namespace) -> int:
    try:
        run_track(args)
    except TrackCliError as exc:
        print(f"follow track: {exc}", file=sys.stderr)
        return 2
    return 0
