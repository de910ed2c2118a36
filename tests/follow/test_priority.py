"""Heavy threads run below the control loop: the calling thread's niceness rises, the
process's other threads keep theirs, and threads it starts inherit it."""

from __future__ import annotations

import os
import sys
import threading

import pytest

from follow.app.priority import lower_this_thread

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread nice")


def _nice_of(tid: int) -> int:
    return os.getpriority(os.PRIO_PROCESS, tid)


def test_lowering_one_thread_leaves_the_others_and_is_inherited() -> None:
    main_before = _nice_of(threading.get_native_id())
    seen: dict[str, int] = {}

    def child() -> None:
        seen["child"] = _nice_of(threading.get_native_id())

    def worker() -> None:
        seen["before"] = _nice_of(threading.get_native_id())
        seen["lowered"] = int(lower_this_thread(3))
        seen["after"] = _nice_of(threading.get_native_id())
        t = threading.Thread(target=child)
        t.start()
        t.join()

    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen["lowered"] == 1
    assert seen["after"] == min(19, seen["before"] + 3)
    assert seen["child"] == seen["after"]  # inherited by the threads it starts
    assert _nice_of(threading.get_native_id()) == main_before  # the loop's thread keeps its own
    assert lower_this_thread(0) is False
