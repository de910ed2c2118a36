"""NanoTrack v2 as the app's tracker (``tracker.type: nanotrack``): it follows in the sim
with the real MAVSDK core and the sim vehicle process, beside SiamAPN for comparison."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import pytest

from follow.core.types import FollowState
from tests.follow.app_harness import REPO_ROOT, app_config, running_app, wait_for_state

NANOTRACK_V2 = REPO_ROOT.parent / "shared" / "models" / "nanotrack" / "v2"
pytestmark = [
    pytest.mark.integration,
    pytest.mark.slow,
    pytest.mark.skipif(not NANOTRACK_V2.is_dir(), reason="shared/models/nanotrack absent"),
]


def test_nanotrack_backend_follows_the_walking_person(tmp_path: Path) -> None:
    config = app_config(
        "tracker.type=nanotrack",
        f"tracker.backbone_onnx={NANOTRACK_V2 / 'nanotrack_backbone_sim.onnx'}",
        f"tracker.head_onnx={NANOTRACK_V2 / 'nanotrack_head_sim.onnx'}",
        tracker="config",
    )

    async def scenario() -> dict[str, Any]:
        async with running_app(config) as (app, _task):
            await wait_for_state(app, FollowState.FOLLOWING, 60.0)
            await asyncio.sleep(8.0)
            state = app.state
            summary = app._finish()
        return {"state": state, "summary": summary}

    out = asyncio.run(scenario())
    summary = out["summary"]
    assert out["state"] == FollowState.FOLLOWING, summary["transitions"][-3:]
    assert summary["tracker"]["backend"] == "nanotrack"
    assert all(summary["tracker"]["sha256"]), summary["tracker"]
    assert summary["target_in_central_30pct_share"] >= 0.9, summary
