"""Control-panel fixtures: a running panel on the sim (small camera frames for speed) and Debian's Chromium for the
browser tests (installed once with apt-get when we are root and it is missing, else the browser tests skip)."""

from __future__ import annotations

from pathlib import Path

import pytest
from rx200_gui_testing import CHROMIUM_FLAGS, Client, find_chromium, install_chromium, panel_config

from rx200_learn.gui.server import Panel


@pytest.fixture(scope="module")
def panel(tmp_path_factory):
    with Panel(panel_config(tmp_path_factory.mktemp("gui"))) as p:
        yield p


@pytest.fixture(scope="module")
def client(panel) -> Client:
    c = Client(panel.url)
    c.wait(lambda s: "colour" in s["frames"], 30, "the first camera frame")
    return c


@pytest.fixture(scope="session")
def chromium_path() -> str:
    path = find_chromium()
    if path is None:
        why = install_chromium()
        path = find_chromium()
        if path is None:
            pytest.skip(f"browser tests need Debian's chromium (/usr/bin/chromium): {why}")
    return path


@pytest.fixture(scope="session")
def browser_context(chromium_path, tmp_path_factory):
    sync_api = pytest.importorskip("playwright.sync_api", reason="pip install -e '.[dev]' (playwright)")
    profile = tmp_path_factory.mktemp("chromium-profile")
    with sync_api.sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(profile), executable_path=chromium_path, headless=True, args=CHROMIUM_FLAGS,
            viewport={"width": 1500, "height": 1000})
        yield ctx
        ctx.close()


@pytest.fixture(scope="session")
def artifacts(tmp_path_factory) -> Path:
    """Where screenshots go: pytest's tmp dir, copied to outputs/gui_test_artifacts by ``save_screenshot``."""
    return tmp_path_factory.mktemp("gui_artifacts")


