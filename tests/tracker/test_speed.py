"""The speed benchmark: MAC count against the spec, and a one-round smoke run."""

from __future__ import annotations

import argparse
import json

import pytest

from follow.cli.bench import add_tracker_bench_options
from tracker import build_siamapn
from tracker.speed import count_macs
from tracker.speed_report import run


def test_mac_count_matches_the_spec() -> None:
    macs = count_macs(build_siamapn())
    assert macs["per_frame"] == pytest.approx(10.0916, abs=5e-4)
    assert macs["per_frame_official"] == pytest.approx(10.1488, abs=5e-4)
    assert macs["template"] == pytest.approx(0.7106, abs=5e-4)


def test_one_round_reports_every_mode() -> None:
    parser = argparse.ArgumentParser()
    add_tracker_bench_options(parser)
    args = parser.parse_args(["--rounds", "1", "--warmup", "0", "--no-cuda"])
    (line,) = run(args)
    json.dumps(line)
    assert [m["mode"] for m in line["modes"]][:3] == [
        "official_fp32_1t",
        "official_fp32_2t",
        "ours_fp32",
    ]
    for key in (
        "p50_ms",
        "p95_ms",
        "fps",
        "gmac_per_frame",
        "params",
        "achieved_gflop_s",
        "peak_gflop_s",
        "ratio_of_peak",
        "threads",
        "dtype",
        "device",
    ):
        assert key in line
    assert line["params"] == 15_149_005
    assert line["fps"] > 0 and line["peak_gflop_s"] > 0
