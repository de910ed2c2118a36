"""Headless Chromium from Debian's packages, driven by Selenium; nothing is downloaded.

A missing browser fails the test that needs it, with the command that installs it (as
.ci/run does), so that the operator page is never skipped into a green run.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

__all__ = ["CHROMEDRIVER", "CHROMIUM", "headless_chromium"]

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")

_MISSING = (
    "Debian's chromium and chromium-driver are not installed: the operator page's test needs "
    "a real browser. Install them with `apt-get update && apt-get install -y chromium "
    "chromium-driver` (as .ci/run does), then run the tests again."
)


def headless_chromium(profile_dir: Path, width_px: int = 1280, height_px: int = 900) -> Any:
    """A Selenium driver for the system Chromium, headless, with a fresh profile.

    The background-networking flags keep Chromium from reaching for the closed network.
    """
    if not (CHROMIUM.is_file() and CHROMEDRIVER.is_file()):
        pytest.fail(_MISSING, pytrace=False)
    os.environ.setdefault("SE_OFFLINE", "true")  # Selenium Manager must not look online
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    options = Options()
    options.binary_location = str(CHROMIUM)
    for flag in (
        "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
        "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--disable-extensions",
        f"--user-data-dir={profile_dir}", f"--window-size={width_px},{height_px}",
    ):  # fmt: skip
        options.add_argument(flag)
    return webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=options)
