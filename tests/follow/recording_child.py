"""A process that records a synthetic flight until it is killed (used by test_recording).

Usage: python recording_child.py OUT_DIR. Prints ``DIR <flight dir>`` and then one line
``T <frame index> <capture time>`` per frame handed to the recorder.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from follow.core.types import FlightMode, FollowState, Frame, Telemetry, VelocityCommand
from follow.recording import Recorder, RecorderConfig

FPS = 30.0


def frame_level(index: int) -> int:
    """The grey level the test expects in frame ``index``."""
    return 20 + (index * 7) % 200


def main(out_dir: str) -> None:
    recorder = Recorder(RecorderConfig(), Path(out_dir), flight_name="killed")
    print("DIR", recorder.flight_dir, flush=True)
    index = 0
    while True:
        t = time.monotonic()
        image = np.full((120, 160, 3), frame_level(index), np.uint8)
        recorder.record_frame(Frame(index, t, image), t)
        telemetry = Telemetry(t_s=t, north_m=0.1 * index, down_m=-10.0, relative_altitude_m=10.0,
                              flight_mode=FlightMode.OFFBOARD, armed=True, in_air=True)  # fmt: skip
        recorder.record_telemetry(telemetry, t_s=t)
        command = VelocityCommand(forward_m_s=1.0)
        recorder.record_setpoint(command, t_s=t)
        recorder.record_result(index, t_s=t, command=command, safe_command=command,
                               state=FollowState.FOLLOWING)  # fmt: skip
        if index % 10 == 0:
            recorder.record_event("tick", t_s=t, index=index)
        print("T", index, repr(t), flush=True)
        index += 1
        time.sleep(max(0.0, t + 1.0 / FPS - time.monotonic()))  # the camera's frame rate


if __name__ == "__main__":
    main(sys.argv[1])
