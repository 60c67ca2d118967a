"""Headless Chromium for the report viewer's tests and timing: the system browser, driven by Playwright."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from nlap_local.core.errors import NlapError

CHROMIUM_ENV = "NLAP_CHROMIUM"
CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
HOW_TO_GET = ("Install Debian's Chromium (`sudo apt-get install chromium`, which gives /usr/bin/chromium), or point "
              f"{CHROMIUM_ENV} at a Chromium or Chrome binary; Playwright comes with the dev extra "
              "(`make .venv/.stamp-dev`). The kit never downloads a browser.")
# Without the background-networking flags Chromium keeps dialling Google's hosts, which a closed network refuses;
# --no-sandbox because CI runs as root, where Chromium's sandbox refuses to start.
FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--disable-default-apps", "--no-first-run",
         "--disable-quic", "--disable-features=Translate,MediaRouter")


def find_chromium() -> Path | None:
    """The Chromium binary: $NLAP_CHROMIUM, else the first known name on PATH; None when there is none."""
    named = os.environ.get(CHROMIUM_ENV)
    if named:
        return Path(named) if Path(named).is_file() else None
    for name in CANDIDATES:
        found = shutil.which(name)
        if found:
            return Path(found)
    return None


def missing_reason() -> str | None:
    """Why a browser cannot be driven here (no Chromium, or no Playwright), with how to fix it; None when it can."""
    if find_chromium() is None:
        named = os.environ.get(CHROMIUM_ENV)
        where = f"{CHROMIUM_ENV}={named} is not a file" if named else "no Chromium on PATH"
        return f"{where}. {HOW_TO_GET}"
    try:
        import playwright  # noqa: F401
    except ImportError:
        return f"Playwright is not installed. {HOW_TO_GET}"
    return None


@contextmanager
def chromium() -> Iterator[Any]:
    """A launched headless Chromium (a Playwright Browser); a clear error when none can be started."""
    reason = missing_reason()
    if reason is not None:
        raise NlapError(f"cannot start a browser: {reason}")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as driver:
        browser = driver.chromium.launch(executable_path=str(find_chromium()), args=list(FLAGS))
        try:
            yield browser
        finally:
            browser.close()
