"""Headless Debian Chromium for the dashboard test, driven by selenium through Debian's
chromedriver (Playwright's own browser download is not reachable here). Skipped, with
the reason, where either is missing, except under PACKTHERM_REQUIRE_BROWSER=1 (CI), where
that is a failure."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

CHROMIUM_FLAGS = (
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--window-size=1400,720", "--hide-scrollbars",
)  # fmt: skip


def require_browser() -> tuple[str, str]:
    """(chromium, chromedriver) paths, or skip (fail in CI) saying what is missing."""
    found = {name: shutil.which(name) for name in ("chromium", "chromedriver")}
    missing = [name for name, path in found.items() if path is None]
    if missing:
        reason = f"{', '.join(missing)} not installed: run tools/browser-test/install-deps.sh"
        if os.environ.get("PACKTHERM_REQUIRE_BROWSER") == "1":
            pytest.fail(reason)
        pytest.skip(reason)
    return found["chromium"], found["chromedriver"]  # type: ignore[return-value]


@contextmanager
def chromium() -> Iterator:
    """A selenium WebDriver on a fresh headless Chromium profile."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    binary, driver = require_browser()
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    with tempfile.TemporaryDirectory(prefix="packtherm-chromium-") as profile:
        for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={profile}"):
            options.add_argument(flag)
        browser = webdriver.Chrome(service=Service(driver), options=options)
        try:
            yield browser
        finally:
            browser.quit()
