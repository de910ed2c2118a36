"""Draw docs/images/pipeline.png: the tick's stages, who runs them, and the layers.

    python docs/diagrams/pipeline.py

Left: one control tick of ``follow.pipeline.step.FollowStep`` in its order, with the live
app's inputs and outputs on one side and the replay's on the other. Right: the layers of
``follow`` as ``pyproject.toml``'s import contract orders them (a package may import the
ones below it only).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

OUT = Path(__file__).resolve().parents[1] / "images" / "pipeline.png"

STAGES = [
    ("speed ratio", "estimation", "what the vehicle flies of a command"),
    ("supervisor: telemetry, frame, track", "safety", "takeover, link, breaches, loss"),
    ("estimator", "estimation", "box -> bearing, range, target velocity"),
    ("supervisor: time checks", "safety", "stalls, timeouts, lost_hold_s"),
    ("gimbal watch", "safety", "gimbal silent or stuck: HOLD; taken: yield"),
    ("lost-target search", "pipeline", "where the tracker should look"),
    ("controller (PID)", "control", "estimate -> velocity command"),
    ("safety filter", "safety", "the envelope: speeds, accelerations, fence"),
    ("gimbal loop", "control", "line of sight -> gimbal rates"),
]
COLOURS = {
    "estimation": "#d8e8f7",
    "safety": "#f7d8d8",
    "pipeline": "#e8e8e8",
    "control": "#dcf2dc",
}
LAYERS = [
    ("cli", "the follow command"),
    ("app | replay", "the live shell; the recorded one"),
    ("operator_ui", "the operator page"),
    ("commands", "one handler for every operator command"),
    ("gcs | mqtt | flight_link | sources\n| tracking | outputs | recording", "I/O and adapters"),
    ("logs", ".tlog and .ulg readers"),
    ("pipeline", "FollowStep: one tick, one operator handler"),
    ("safety", "supervisor, envelope, actions, mode authority, dead-man, gimbal watch"),
    ("control", "PID visual servoing, the gimbal loop"),
    ("estimation", "estimator, speed ratio, gimbal attitude"),
    ("config", "typed settings"),
    ("core", "value types, camera model, time, data files"),
]


def _box(ax, x, y, w, h, text, colour, size=9.0, weight="normal"):
    ax.add_patch(
        FancyBboxPatch(
            (x, y),
            w,
            h,
            boxstyle="round,pad=0.02,rounding_size=0.08",
            fc=colour,
            ec="#555555",
            lw=1.0,
        )
    )
    ax.text(x + w / 2, y + h / 2, text, ha="center", va="center", fontsize=size, weight=weight)


def _arrow(ax, a, b):
    ax.add_patch(FancyArrowPatch(a, b, arrowstyle="-|>", mutation_scale=12, color="#555555"))


def main() -> None:
    fig = plt.figure(figsize=(14.5, 8.6))
    ax = fig.add_axes((0.0, 0.0, 0.62, 1.0))
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 12)
    ax.axis("off")
    ax.text(
        5,
        11.55,
        "one control tick: FollowStep.tick (follow/pipeline/step.py)",
        ha="center",
        fontsize=12,
        weight="bold",
    )
    top, pitch, height = 10.5, 1.0, 0.72
    for i, (name, pkg, what) in enumerate(STAGES):
        y = top - i * pitch
        _box(ax, 3.1, y, 3.8, height, f"{name}\n[{pkg}]  {what}", COLOURS[pkg], 8.2)
        if i:
            _arrow(ax, (5.0, y + pitch), (5.0, y + height))
    _box(
        ax,
        0.1,
        7.3,
        2.4,
        3.7,
        "the live app\n(follow.app)\n\ntelemetry: MAVSDK\ntrack: the tracking\nthread"
        "\nframe: the pump\noperator events:\nMQTT, page, GCS",
        "#fff4d6",
        8.5,
    )
    _box(
        ax,
        7.5,
        7.3,
        2.4,
        3.7,
        "the replay\n(follow.replay)\n\ntelemetry, track,\nframe time:\nthe recording\n"
        "operator events:\nthe recording",
        "#fff4d6",
        8.5,
    )
    _arrow(ax, (2.5, 9.4), (3.1, 10.6))
    _arrow(ax, (7.5, 9.4), (6.9, 10.6))
    _box(
        ax,
        0.1,
        0.5,
        2.4,
        3.6,
        "live: actions through\nthe flight link,\nthe command sent,\nthe search to the\n"
        "tracker, the dead-man\nfed, the tick recorded",
        "#fff4d6",
        8.5,
    )
    _box(
        ax,
        7.5,
        0.5,
        2.4,
        3.6,
        "replay: the command\nand state compared\nwith the recorded\nones, tick by tick",
        "#fff4d6",
        8.5,
    )
    _box(
        ax,
        3.1,
        0.55,
        3.8,
        1.0,
        "TickOutput: actions, safe command,\nstate, search pixel, gimbal rates",
        "#ffffff",
        9,
        "bold",
    )
    _arrow(ax, (5.0, top - (len(STAGES) - 1) * pitch), (5.0, 1.55))
    _arrow(ax, (3.1, 1.05), (2.5, 2.2))
    _arrow(ax, (6.9, 1.05), (7.5, 2.2))

    lx = fig.add_axes((0.63, 0.0, 0.37, 1.0))
    lx.set_xlim(0, 10)
    lx.set_ylim(0, 12)
    lx.axis("off")
    lx.text(
        5, 11.55, "the layers of follow/ (import-linter)", ha="center", fontsize=12, weight="bold"
    )
    step = 10.6 / len(LAYERS)
    for i, (name, what) in enumerate(LAYERS):
        y = 10.9 - (i + 1) * step
        outer = i < 6
        colour = "#fff4d6" if outer else "#e8e8e8"
        _box(
            lx,
            0.3,
            y + 0.08,
            9.4,
            step - 0.16,
            f"{name}: {what}",
            colour,
            8.3,
            "bold" if name == "pipeline" else "normal",
        )
    lx.text(
        5,
        0.15,
        "each may import only those below it; sim imports follow.core alone",
        ha="center",
        fontsize=8.5,
        style="italic",
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
