"""The speed benchmark: MAC count against the spec, and a one-round smoke run."""

from __future__ import annotations

import argparse
import json

import pytest

from follow.cli.bench import add_tracker_bench_options
from tracker import build_siamapn
from tracker.inference import cpu_supports_bf16
from tracker.speed import ModeTiming, count_macs, time_modes
from tracker.speed_report import run
from tracker.weights import load_weights


def test_mac_count_matches_the_spec() -> None:
    macs = count_macs(build_siamapn())
    assert macs["per_frame"] == pytest.approx(10.0916, abs=5e-4)
    assert macs["per_frame_official"] == pytest.approx(10.1488, abs=5e-4)
    assert macs["template"] == pytest.approx(0.7106, abs=5e-4)


def test_one_round_reports_every_mode() -> None:
    parser = argparse.ArgumentParser()
    add_tracker_bench_options(parser)
    args = parser.parse_args(["--rounds", "1", "--warmup", "0", "--burst", "2", "--no-cuda"])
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
    shipped = load_weights(None)  # the default the bench times
    assert line["params"] == sum(p.numel() for p in shipped.parameters())
    assert line["backbone"] == shipped.config.backbone
    assert set(line["cpu"]) >= {"avx2", "avx512", "amx", "native_bf16"}
    assert line["burst"] == 2
    if cpu_supports_bf16():  # the plain bf16 graph timed beside the packed one, last
        names = [m["mode"] for m in line["modes"]]
        assert names[-2:] == ["ours_bf16_plain", "ours_bf16"]
    assert line["fps"] > 0 and line["peak_gflop_s"] > 0


def test_a_burst_times_all_but_its_first_step() -> None:
    calls: list[str] = []
    a = ModeTiming("a", 1, lambda: calls.append("a"), [])
    b = ModeTiming("b", 1, lambda: calls.append("b"), [])
    time_modes([a, b], rounds=2, warmup=1, burst=3)
    assert calls == ["a"] * 3 + ["b"] * 3 + ["a"] * 3 + ["b"] * 3 + ["a"] * 3 + ["b"] * 3
    assert len(a.latencies_s) == len(b.latencies_s) == 2 * 2
    single = ModeTiming("s", 1, lambda: None, [])
    time_modes([single], rounds=3, warmup=0, burst=1)
    assert len(single.latencies_s) == 3
    with pytest.raises(ValueError, match="burst"):
        time_modes([single], rounds=1, warmup=0, burst=0)
