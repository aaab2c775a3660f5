"""End to end in headless Chromium (Playwright driving Debian's chromium): calibrate, the world point under the
cursor, click to grab / click to drop, teach and repeat with the plots, and an expert run, on the sim, through
the page's own controls. Screenshots go to pytest's tmp dir and outputs/gui_test_artifacts/."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from rx200_gui_testing import Client, save_screenshot

from rx200_learn.vision.calibration import load_calibration


@pytest.fixture(scope="module")
def page(browser_context, panel):
    pg = browser_context.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(panel.url + "/")
    pg.wait_for_function("() => typeof images !== 'undefined' && images.colour !== undefined", timeout=30_000)
    pg.errors = errors
    yield pg
    assert not errors, f"JavaScript errors on the page: {errors}"
    pg.close()


@pytest.fixture(scope="module")
def api(panel) -> Client:
    return Client(panel.url)


def _page_xy(page, view: str, uv) -> tuple[float, float]:
    """Page coordinates of frame pixel ``uv`` of a view's canvas."""
    box = page.locator(f"#view-{view}").bounding_box()
    w, h = page.evaluate(f"() => [document.getElementById('view-{view}').width, "
                         f"document.getElementById('view-{view}').height]")
    return box["x"] + uv[0] * box["width"] / w, box["y"] + uv[1] * box["height"] / h


def _wait_text(page, selector: str, text: str, timeout: float = 30_000) -> None:
    page.wait_for_function(f"() => document.querySelector({selector!r}).textContent.includes({text!r})",
                           timeout=timeout)


def _wait_plots(page, run_id: int) -> None:
    """Until both plots of the last run (Figs. 8-9) have loaded on the page."""
    page.wait_for_function(f"() => ['plot-joints', 'plot-path'].every(id => {{ const i = document.getElementById(id);"
                           f" return i.src.includes('run={run_id}') && i.complete && i.naturalWidth > 300; }})",
                           timeout=20_000)


def test_calibrate_button(page, api, artifacts):
    assert "not calibrated" in page.inner_text("#calib-result")
    page.click("#calibrate")
    _wait_text(page, "#calib-result", "reprojection rms")
    text = page.inner_text("#calib-result")
    assert "4 tags [1, 2, 3, 4]" in text and "simulator's true camera" in text
    rms = float(re.search(r"reprojection rms ([0-9.]+) px", text).group(1))
    assert rms < 0.5
    page.wait_for_function("() => images.rectified !== undefined && S.detections.blocks.length > 0", timeout=20_000)
    assert page.locator("#det-rows tr").count() == len(api.state()["detections"]["blocks"])
    save_screenshot(page, artifacts, "01_calibrated.png")


def test_world_coordinates_under_the_cursor(page, api, artifacts):
    s = api.state()
    b = s["detections"]["blocks"][0]
    page.mouse.move(*_page_xy(page, "colour", b["pixel"]))
    page.wait_for_function("() => /\\(-?\\d+, -?\\d+, -?\\d+\\) mm/.test(document.getElementById("
                           "'cursor-readout').textContent)", timeout=10_000)
    text = page.inner_text("#cursor-readout")
    x, y, z = (float(v) for v in re.search(r"\((-?\d+), (-?\d+), (-?\d+)\) mm", text).groups())
    bx, by, bz = b["position_mm"]
    assert math.hypot(x - bx, y - by) < 8 and abs(z - bz) < 6, (text, b)
    assert b["colour"] in text
    save_screenshot(page, artifacts, "02_hover_world_xyz.png")


def test_click_to_grab_then_click_to_drop(page, api, panel, artifacts):
    s = api.state()
    b = next(x for x in s["detections"]["blocks"] if x["size"] == "large")
    page.mouse.click(*_page_xy(page, "colour", b["pixel"]))
    _wait_text(page, "#message", "grab")
    # the plan list: the note + above, grasp, lift
    page.wait_for_function("() => document.querySelectorAll('#plan-list li').length === 4", timeout=10_000)
    assert "grasp" in page.inner_text("#plan-list")
    s = api.wait(lambda s: s["busy"] is None and s["holding"], 60, "the grab")
    _wait_text(page, "#click-hint", "holding")
    save_screenshot(page, artifacts, "03_grabbed.png")
    cal = load_calibration(Path(panel.controller.cfg.output_dir) / "calibration.yaml")
    target = np.array([b["position_mm"][0] - 100.0, b["position_mm"][1] + 60.0, 0.0])
    uv = cal.camera.project(target[None])[0][0]
    page.mouse.click(*_page_xy(page, "colour", uv))
    page.wait_for_function("() => S.plan && S.plan.kind === 'drop'", timeout=10_000)
    api.wait(lambda s: s["busy"] is None and not s["holding"], 60, "the drop")

    def arrived(s):
        return any(x["colour"] == b["colour"] and math.hypot(x["position_mm"][0] - target[0],
                                                             x["position_mm"][1] - target[1]) < 15
                   for x in s["detections"]["blocks"])

    s = api.wait(arrived, 15, f"the {b['colour']} cube detected at the drop point {target[:2]}")
    _wait_plots(page, s["last_run"]["id"])
    save_screenshot(page, artifacts, "04_dropped.png")


def test_teach_and_repeat_with_plots(page, api, artifacts):
    page.click("#clear")
    poses = (["35", "-20", "10", "45", "0"], ["-35", "0", "-5", "60", "30"])
    for k, pose in enumerate(poses):
        for i, v in enumerate(pose):
            page.fill(f"#joint-{i}", v)
        run_before = (api.state()["last_run"] or {}).get("id", 0)
        page.click("#move-joints")
        # this move's own run (the previous move's record satisfies a check by name alone: the click would race it)
        api.wait(lambda s, before=run_before: s["busy"] is None and s["last_run"]["id"] > before
                 and s["last_run"]["name"] == "move joints", 30, "the move")
        if k == 1:
            page.click("#grip-close")
            api.wait(lambda s: s["busy"] is None and s["arm"]["gripper_command"] == 0.0, 30, "the gripper")
        page.click("#teach")
        page.wait_for_function(f"() => document.querySelectorAll('#teach-list li').length === {k + 1}")
    run_before = api.state()["last_run"]["id"]
    page.click("#sleep")
    api.wait(lambda s: s["busy"] is None and s["last_run"]["id"] > run_before, 30, "the sleep pose")
    run_before = api.state()["last_run"]["id"]
    page.click("#repeat")
    s = api.wait(lambda s: s["busy"] is None and s["last_run"]["id"] > run_before, 60, "the repeat")
    assert s["last_run"]["name"] == "repeat" and s["last_run"]["result"]["status"] == "done"
    np.testing.assert_allclose(s["arm"]["q_deg"], [float(v) for v in poses[1]], atol=1.5)
    _wait_plots(page, s["last_run"]["id"])
    measured = [float(page.inner_text(f"#jm-{i}")) for i in range(5)]
    np.testing.assert_allclose(measured, [float(v) for v in poses[1]], atol=1.5)
    assert "z" in page.inner_text("#tool-readout")
    save_screenshot(page, artifacts, "05_teach_repeat_plots.png")


def test_expert_run_with_progress_stays_responsive(page, api, artifacts):
    page.select_option("#task-select", "click_to_grab")
    page.select_option("#level", "1")
    page.fill("#seed", "4")
    page.click("#run-task")
    page.wait_for_function("() => document.getElementById('progress-text').textContent.includes('sim')",
                           timeout=30_000)
    first = page.inner_text("#progress-text")
    page.wait_for_function(f"() => document.getElementById('progress-text').textContent !== {first!r}",
                           timeout=10_000)  # the page keeps updating while the expert works
    page.wait_for_function("() => document.getElementById('task-result').textContent.includes('seed 4')",
                           timeout=120_000)
    assert "success" in page.inner_text("#task-result"), page.inner_text("#task-result")
    _wait_plots(page, api.state()["last_run"]["id"])
    save_screenshot(page, artifacts, "06_expert_run.png")
