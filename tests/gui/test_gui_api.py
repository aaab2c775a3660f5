"""The control panel's HTTP API without a browser, on the real sim and perception pipeline (one panel per module;
tests run in file order: calibrate, hover, click to grab / drop, teach and repeat, expert run)."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from rx200_learn.gui import backend as gui_backend
from rx200_learn.gui import recording
from rx200_learn.gui.backend import BackendUnavailable, RealBackend
from rx200_learn.gui.motion import PlanError, plan_drop
from rx200_learn.kinematics import default_model


def _calibrated(client) -> dict:
    s = client.state()
    if s["calibration"] is None:
        status, cal = client.post("/api/calibrate")
        assert status == 200, cal
    return client.wait(lambda s: s["calibration"] is not None and s["detections"]["blocks"], 30, "detections")


def test_page_and_static_files(client):
    status, ctype, body = client.raw("/")
    assert status == 200 and ctype.startswith("text/html")
    assert b"/static/app.js" in body and b"Calibrate" in body
    for name, kind in (("app.js", "javascript"), ("style.css", "css")):
        status, ctype, body = client.raw(f"/static/{name}")
        assert status == 200 and kind in ctype and len(body) > 500
    assert b"http" not in client.raw("/")[2].replace(b"http-equiv", b"")  # no CDN: nothing loaded from outside
    assert client.raw("/static/../server.py")[0] == 404
    assert client.get("/api/nope")[0] == 404


def test_state_before_calibration(client):
    s = client.state()
    assert s["backend"]["name"] == "sim" and s["backend"]["camera"] == [640, 360]
    assert s["busy"] is None and s["scene"]["task"] == "click_to_grab"
    assert len(s["arm"]["q_deg"]) == 5 and s["arm"]["gripper_command"] == 1.0
    np.testing.assert_allclose(s["arm"]["q_rad"], default_model().sleep_pose, atol=1e-3)
    assert "x" in s["arm"]["tool"] and "pitch_deg" in s["arm"]["tool"]
    assert set(s["tasks"]) >= {"click_to_grab", "pick_and_sort", "teach_and_repeat"}
    status, ctype, jpg = client.raw("/api/frame/colour.jpg")
    assert status == 200 and ctype == "image/jpeg" and jpg[:2] == b"\xff\xd8"
    assert client.raw("/api/frame/depth.jpg")[0] == 200
    status, ctype, body = client.raw("/api/frame/rectified.jpg")
    assert status == 404 and b"alibrate" in body
    status, err = client.get("/api/world?u=320&v=200")
    assert status == 409 and "Calibrate" in err["error"]
    status, err = client.post("/api/click", {"u": 320, "v": 200})
    assert status == 409 and "Calibrate" in err["error"]


def test_calibrate_shows_tags_and_reprojection_error(client):
    status, cal = client.post("/api/calibrate")
    assert status == 200, cal
    assert cal["tag_ids"] == [1, 2, 3, 4]
    assert cal["reprojection_rms_px"] < 0.5 and cal["reprojection_max_px"] < 1.0
    assert cal["sim_truth_error"]["position_mm"] < 3.0
    assert len(cal["tags"]) == 4 and all(len(t["corners_px"]) == 4 and len(t["reprojected_px"]) == 4
                                         for t in cal["tags"])
    s = _calibrated(client)
    grid = s["grid"]
    assert grid["spacing_mm"] == 50.0 and len(grid["image_px"]) == len(grid["world_mm"]) > 200
    # the projected grid point of (0, 300) lies where the world point under it is (0, 300, ~0)
    k = grid["world_mm"].index([0.0, 300.0])
    status, w = client.get(f"/api/world?u={grid['image_px'][k][0]}&v={grid['image_px'][k][1]}")
    assert status == 200 and math.hypot(w["x"], w["y"] - 300) < 5 and abs(w["z"]) < 5
    assert client.raw("/api/frame/rectified.jpg")[0] == 200 or client.wait(
        lambda s: "rectified" in s["frames"], 10, "a rectified frame")


def test_world_under_the_cursor_matches_detections(client):
    s = _calibrated(client)
    truth = {b.spec.colour: b for b in _scene_blocks(client)}
    for b in s["detections"]["blocks"]:
        status, w = client.get(f"/api/world?view=colour&u={b['pixel'][0]}&v={b['pixel'][1]}")
        assert status == 200
        t = truth[b["colour"]]
        assert math.hypot(w["x"] - t.x, w["y"] - t.y) < 6, (b, w)
        assert abs(w["z"] - b["position_mm"][2]) < 5 and b["colour"] in w["block"]
        status, wr = client.get(f"/api/world?view=rectified&u={b['rect_px'][0]}&v={b['rect_px'][1]}")
        assert status == 200 and math.hypot(wr["x"] - b["position_mm"][0], wr["y"] - b["position_mm"][1]) < 3
        assert abs(wr["z"] - b["position_mm"][2]) < 6
    assert client.get("/api/world?u=5000&v=1")[0] == 400
    assert client.get("/api/world?u=nan&v=1")[0] == 400
    assert client.get("/api/world?u=1")[0] == 400
    assert client.get("/api/world?view=side&u=1&v=1")[0] == 400


def _scene_blocks(client):
    """The scene's initial layout, rebuilt from the task episode (test oracle only)."""
    from rx200_learn.tasks.registry import make_task

    sc = client.state()["scene"]
    return make_task(sc["task"], sc["level"]).sample_episode(np.random.default_rng(sc["seed"])).layout.blocks


def test_click_to_grab_and_drop_moves_the_cube(client):
    s = _calibrated(client)
    status, err = client.post("/api/click", {"u": 2, "v": 2})
    assert status == 400 and "off the board" in err["error"]
    red = next(b for b in s["detections"]["blocks"] if b["colour"] == "red")
    s = client.wait(lambda s: _slot_at(s, red["position_mm"]) is not None, 10, "the perceived state's slot of red")
    slot = _slot_at(s, red["position_mm"])["slot"]
    status, plan = client.post("/api/click", {"view": "colour", "u": red["pixel"][0], "v": red["pixel"][1]})
    assert status == 200, plan
    assert plan["kind"] == "grab" and "red" in plan["note"]
    assert [st["label"] for st in plan["stages"]] == ["above", "grasp", "lift"]
    assert all(len(st["pixel"]) == 2 for st in plan["stages"]) and len(plan["path_px"]) > 3
    above, grasp = plan["stages"][0]["tool_mm"], plan["stages"][1]["tool_mm"]
    assert math.hypot(above[0] - red["position_mm"][0], above[1] - red["position_mm"][1]) < 1
    assert above[2] > grasp[2] + 50
    status, busy = client.post("/api/click", {"u": red["pixel"][0], "v": red["pixel"][1]})
    assert status == 409 and "busy" in busy["error"]
    s = client.wait_idle()
    assert s["holding"], s["log"][-3:]
    assert s["arm"]["gripper_gap_mm"] > 30  # the large cube is between the jaws
    held = next(o for o in s["object_state"] if o["slot"] == slot)  # the object state follows it with the tool
    assert held["status"] == "held" and held["position_mm"][2] > red["position_mm"][2] + 20, held
    # drop it on the board 120 mm to the right (rectified view click)
    target = (red["position_mm"][0] + 120.0, red["position_mm"][1])
    cal_rect = _rect_px(s, target)
    status, plan = client.post("/api/click", {"view": "rectified", "u": cal_rect[0], "v": cal_rect[1]})
    assert status == 200 and plan["kind"] == "drop", plan
    seq = client.wait_idle()["frames"]["colour"]
    s = client.wait(lambda s: s["detections"]["seq"] > seq, 10, "detections of a frame after the drop")
    assert not s["holding"]
    blocks = s["detections"]["blocks"]
    moved = next(b for b in blocks if b["colour"] == "red")
    assert math.hypot(moved["position_mm"][0] - target[0], moved["position_mm"][1] - target[1]) < 15, moved
    placed = next(o for o in s["object_state"] if o["slot"] == slot)  # put down where released, same slot
    assert placed["status"] != "held" and math.dist(placed["position_mm"][:2], moved["position_mm"][:2]) < 10, placed
    assert len(placed["pixel"]) == 2 and len(placed["rect_px"]) == 2
    assert s["last_run"]["name"] == "click to drop" and s["last_run"]["result"]["status"] == "done"


def _slot_at(state, position_mm, within_mm: float = 10.0) -> dict | None:
    """The perceived object state's slot whose cube is within ``within_mm`` (xy) of a detected position."""
    return next((o for o in state["object_state"] if math.dist(o["position_mm"][:2], position_mm[:2]) < within_mm),
                None)


def _rect_px(state, xy):
    """Rectified pixel of a board point from the grid (the rectified view is an affine map of the board)."""
    g = state["grid"]
    w, r = np.array(g["world_mm"]), np.array(g["rect_px"])
    A, *_ = np.linalg.lstsq(np.c_[w, np.ones(len(w))], r, rcond=None)
    return (np.array([*xy, 1.0]) @ A).tolist()


def test_arm_moves_and_the_page_stays_responsive(client):
    client.wait_idle()
    status, err = client.post("/api/joints", {"deg": [0, 0, 0, 0, 500]})
    assert status == 400 and "wrist_rotate" in err["error"] and "limits" in err["error"]
    assert client.post("/api/joints", {"deg": [1, 2]})[0] == 400
    assert client.post("/api/joints", {"deg": "x"})[0] == 400
    assert client.post("/api/joints", {})[0] == 400
    assert client.post("/api/joints", data=b"{not json")[0] == 400
    form = urllib.request.Request(client.url + "/api/joints", b'{"deg": [0, 0, 0, 0, 0]}',
                                  {"Content-Type": "text/plain"})  # what another site's form could send
    assert client._do(form)[0] == 415
    rebound = urllib.request.Request(client.url + "/api/sleep", b"{}", {"Content-Type": "application/json",
                                                                        "Host": "evil.example:8000"})
    assert client._do(rebound)[0] == 403  # a DNS-rebinding page cannot post either
    assert client.post("/api/gripper", {"open": "false"})[0] == 400
    status, plan = client.post("/api/joints", {"deg": [60, -20, 10, 30, 0]})
    assert status == 200, plan
    poses = []
    while (st := client.state())["busy"]:
        poses.append(tuple(st["arm"]["q_deg"]))
    # the page is answered while the arm moves (HTTP never waits for the move), and sees it move
    assert len(set(poses)) >= 3, poses
    s = client.state()
    np.testing.assert_allclose(s["arm"]["q_deg"], [60, -20, 10, 30, 0], atol=1.5)
    assert s["last_run"]["name"] == "move joints"


def test_stop_halts_a_move(client):
    client.wait_idle()
    assert client.post("/api/stop")[1] == {"stopping": None}
    status, _ = client.post("/api/joints", {"deg": [-60, -30, 20, 40, 0]})
    assert status == 200
    assert client.post("/api/stop")[1] == {"stopping": "move joints"}  # at once: the move is a fraction of a second
    s = client.wait_idle(10)
    assert s["last_run"]["result"]["status"] == "stopped"
    assert abs(s["arm"]["q_deg"][0] + 60) > 5  # it did not get there
    # and holds where it stopped: once the servos have braked (half a simulated second; on a loaded machine the
    # sim runs slower than the wall clock), it stays put for the next half second
    s1 = client.wait(lambda st: st["arm"]["t"] > s["arm"]["t"] + 0.5, 10, "half a simulated second after the stop")
    assert np.max(np.abs(np.subtract(s1["arm"]["q_deg"], s["arm"]["q_deg"]))) < 5  # braking took only a little
    s2 = client.wait(lambda st: st["arm"]["t"] > s1["arm"]["t"] + 0.5, 10, "half a simulated second more")
    np.testing.assert_allclose(s2["arm"]["q_deg"], s1["arm"]["q_deg"], atol=1.0)


def test_teach_repeat_clear_and_plots(client):
    _calibrated(client)  # the taught waypoints carry their pixel only once the camera is calibrated
    client.wait_idle()
    client.post("/api/clear")
    status, err = client.post("/api/repeat")
    assert status == 400 and "Teach" in err["error"]
    poses = ([30, -10, 10, 40, 0], [-30, 0, 0, 50, 20])
    for pose in poses:
        assert client.post("/api/joints", {"deg": pose})[0] == 200
        client.wait_idle()
        status, r = client.post("/api/teach")
        assert status == 200
    assert client.post("/api/gripper", {"open": False})[0] == 200
    client.wait_idle()
    client.post("/api/teach")
    s = client.state()
    assert [w["gripper"] for w in s["teach"]] == [1.0, 1.0, 0.0] and all("pixel" in w for w in s["teach"])
    assert client.post("/api/sleep")[0] == 200
    client.wait_idle()
    status, plan = client.post("/api/repeat")
    assert status == 200 and plan["kind"] == "repeat" and len(plan["stages"]) == 3
    s = client.wait_idle()
    run = s["last_run"]
    assert run["name"] == "repeat" and run["result"]["status"] == "done"
    labels = [m["label"] for m in run["marks"]]
    assert [x for x in labels if x.startswith("waypoint")] == ["waypoint 1", "waypoint 2", "waypoint 3"]
    assert labels.index("open") == 1 and labels[-1] == "close"  # opened as taught at 1, closed at 3
    np.testing.assert_allclose(s["arm"]["q_deg"], poses[1], atol=1.5)
    assert s["arm"]["gripper_command"] == 0.0
    for kind in ("joints", "path"):
        status, ctype, png = client.raw(f"/api/plot/{kind}.png")
        assert status == 200 and ctype == "image/png" and png[:4] == b"\x89PNG" and len(png) > 20_000
        assert client.raw(f"/api/plot/{kind}.png")[2] == png  # rendered once per run
    assert client.raw("/api/plot/pie.png")[0] == 400
    assert client.post("/api/clear")[1] == {"waypoints": 0}
    assert client.post("/api/gripper", {"open": True})[0] == 200
    client.wait_idle()


def test_expert_runs_a_task_with_progress(client):
    client.wait_idle()
    assert client.post("/api/task", {"task": "nope"})[0] == 400
    assert client.post("/api/task", {"task": "click_to_grab", "level": 9})[0] == 400
    status, r = client.post("/api/task", {"task": "click_to_grab", "level": 1, "seed": 3})
    assert status == 200, r
    s = client.wait(lambda s: s["progress"].get("score") is not None, 30, "expert progress")
    assert 0 <= s["progress"]["fraction"] <= 1 and s["busy"].startswith("expert click_to_grab")
    s = client.wait_idle(120)
    res = s["last_run"]["result"]
    assert res["status"] == "done" and res["episode"]["success"], res
    assert s["scene"] == {**s["scene"], "task": "click_to_grab", "level": 1, "seed": 3}
    assert any(m["label"] == "close" for m in s["last_run"]["marks"])
    status, r = client.post("/api/scene", {"task": "pick_and_sort", "level": 1, "seed": 1})
    assert status == 200
    s = client.wait_idle()
    assert s["scene"]["task"] == "pick_and_sort" and "small" in s["scene"]["instruction"] + "large"


def test_the_learned_skill_runs_a_task_under_the_experts_plan(client):
    client.wait_idle()
    status, err = client.post("/api/task", {"task": "click_to_grab", "level": 1, "mover": "nope"})
    assert status == 400 and "mover" in err["error"]
    status, r = client.post("/api/task", {"task": "click_to_grab", "level": 1, "seed": 120000, "mover": "skill"})
    assert status == 200 and r["mover"] == "skill", r
    s = client.wait(lambda s: (s["busy"] or "").startswith("skill click_to_grab"), 30, "the skill run")
    s = client.wait_idle(240)
    res = s["last_run"]["result"]
    assert res["status"] == "done" and res["episode"]["seed"] == 120000, res  # judged by the task, either way
    assert any(m["label"] == "close" for m in s["last_run"]["marks"])  # the skill closed the gripper on its own


def test_real_backend_unavailable_is_reported(client, monkeypatch):
    monkeypatch.setattr(gui_backend, "REAL_BACKEND", "rx200_learn.no_such_hardware:RealArmBackend")
    with pytest.raises(BackendUnavailable, match="not available"):
        RealBackend()
    client.wait_idle()
    status, r = client.post("/api/backend", {"name": "real"})
    assert status == 200 and r["pending"]
    s = client.wait_idle()
    assert s["backend"]["name"] == "sim" and "not available" in s["backend"]["error"]
    assert any("real backend unavailable" in e["message"] for e in s["log"] if e["level"] == "error")
    assert client.post("/api/backend", {"name": "moon"})[0] == 400
    assert client.post("/api/torque", {"on": False})[0] == 400  # the sim has no torque switch


def test_record_is_disabled_without_rx200_record(client, monkeypatch):
    monkeypatch.setattr(recording, "record_command", lambda: None)
    s = client.state()
    assert s["record"]["available"] is False and "rx200-record" in s["record"]["reason"]
    status, err = client.post("/api/record", {"task": "click_to_grab", "level": 1, "episodes": 1})
    assert status == 400 and "rx200-record" in err["error"]


def test_recorder_runs_the_command_and_shows_progress(tmp_path, monkeypatch):
    script = ("import sys,time\nprint(' '.join(sys.argv[1:]))\n"
              "for i in range(3): sys.stderr.write(f'\\rrecording {i + 1}/3'); sys.stderr.flush()\n"
              "print('\\ndone')\n")
    monkeypatch.setattr(recording, "record_command", lambda: [sys.executable, "-c", script])
    rec = recording.Recorder(tmp_path / "ds")
    out = rec.start("click_to_grab", 1, 5, 3)
    assert "--episodes=3" in out["command"] and "--seed=5" in out["command"] and "--source.type=expert" in \
        out["command"]
    deadline = time.monotonic() + 20
    while rec.status()["running"] and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.2)
    st = rec.status()
    assert st["returncode"] == 0 and st["lines"][-2:] == ["recording 3/3", "done"], st["lines"]
    assert sum(x.startswith("recording ") for x in st["lines"]) == 1  # tqdm redraws replace the line


def test_plan_drop_reports_unreachable_points():
    with pytest.raises(PlanError, match="out of the arm's reach"):
        plan_drop((0.0, 900.0), 0.0, 38.0, default_model().sleep_pose, default_model())


@pytest.mark.parametrize("signals", [(signal.SIGINT,), (signal.SIGTERM,), (signal.SIGHUP,),
                                     (signal.SIGTERM, signal.SIGINT)], ids=["int", "term", "hup", "term-int"])
def test_cli_serves_and_quits(tmp_path, signals):
    """Ctrl-C, SIGTERM (a service manager) and SIGHUP (a closed terminal) run the same shutdown; a second signal
    while it stops is noted and does not cut it short."""
    proc = subprocess.Popen([sys.executable, "-m", "rx200_learn.scripts.rx200_gui", "--port=0", "--camera_width=320",
                             "--camera_height=180", f"--output_dir={tmp_path}"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # Ctrl-C works
                            # even when pytest runs in the background (``cmd &`` ignores SIGINT for children)
    try:
        line = [""]
        reader = threading.Thread(target=lambda: line.__setitem__(0, proc.stdout.readline()), daemon=True)
        reader.start()
        reader.join(60)
        m = re.search(r"open (http://127\.0\.0\.1:\d+)/", line[0])
        assert m, line[0]
        with urllib.request.urlopen(m.group(1) + "/api/state", timeout=30) as r:
            assert json.loads(r.read())["backend"]["camera"] == [320, 180]
        proc.send_signal(signals[0])
        if len(signals) > 1:
            assert proc.stdout.readline().startswith("rx200-gui: stopping")
            proc.send_signal(signals[1])
        assert proc.wait(30) == 0
        err = proc.stderr.read()
        assert "Traceback" not in err and ("already stopping" in err) == (len(signals) > 1), err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_cli_reports_a_busy_port(panel):
    port = panel.server.server_address[1]
    out = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_gui", f"--port={port}", "--camera_width=320",
                          "--camera_height=180"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "cannot listen" in out.stderr and "--port" in out.stderr


def test_real_arm_path_with_a_fake_arm(client, monkeypatch):
    """The real-arm backend adapter and the panel's switch, on a gym-like fake arm (the sim underneath)."""
    import rx200_gui_testing

    rx200_gui_testing.FakeRealArm.instances.clear()
    monkeypatch.setattr(gui_backend, "REAL_BACKEND", "rx200_gui_testing:FakeRealArm")
    client.wait_idle()
    assert client.post("/api/backend", {"name": "real"})[0] == 200
    s = client.wait(lambda s: s["busy"] is None and s["backend"]["name"] == "real", 60, "the real backend")
    assert s["backend"]["realtime"] and s["backend"]["camera"] == [640, 360] and s["calibration"] is None
    arm = rx200_gui_testing.FakeRealArm.instances[-1]
    status, cal = client.post("/api/calibrate")
    assert status == 200 and cal["tag_ids"] == [1, 2, 3, 4] and "sim_truth_error" not in cal
    assert client.post("/api/torque", {"on": False}) == (200, {"torque": False})
    assert client.post("/api/teach")[0] == 200
    status, err = client.post("/api/joints", {"deg": [10, 0, 0, 0, 0]})
    assert status == 409 and "Torque on" in err["error"]  # no motion while the arm is limp
    assert client.post("/api/torque", {"on": True}) == (200, {"torque": True})
    n = arm.actions
    time.sleep(0.5)
    assert arm.robot.arm.calls == ["torque_off", "hold", "torque_on"]  # goals := the pose, then torque
    assert arm.actions > n > 0  # the loop keeps streaming targets to the arm
    status, err = client.post("/api/task", {"task": "click_to_grab"})
    assert status == 400 and "click" in err["error"]  # on the real arm the page's clicks are click_to_grab
    status, err = client.post("/api/task", {"task": "pick_and_sort", "level": 1, "mover": "skill"})
    assert status == 400 and "simulator only" in err["error"]
    assert client.post("/api/scene", {"task": "pick_and_sort"})[0] == 400  # a real board is set up by hand
    status, r = client.post("/api/task", {"task": "pick_and_sort", "level": 1})
    assert status == 200, r
    s = client.wait(lambda s: "moves" in s["progress"].get("stage", ""), 30, "the real-arm expert's progress")
    assert s["busy"] == "expert pick_and_sort L1 (real arm)"
    client.post("/api/stop")
    s = client.wait_idle(20)
    assert s["last_run"]["result"]["status"] == "stopped" and s["last_run"]["samples"] > 0
    assert client.post("/api/backend", {"name": "sim"})[0] == 200
    s = client.wait(lambda s: s["busy"] is None and s["backend"]["name"] == "sim", 60, "the sim backend")
    assert arm.closed and s["backend"]["error"] == ""
    client.post("/api/clear")


def test_record_a_dataset_with_rx200_record(client):
    """One expert episode recorded from the panel by the real rx200-record (skipped where it is not installed)."""
    if recording.record_command() is None:
        pytest.skip("rx200-record (rx200_learn.data) is not installed")
    status, r = client.post("/api/record", {"task": "click_to_grab", "level": 1, "seed": 0, "episodes": 1})
    assert status == 200, r
    assert client.post("/api/record", {"task": "click_to_grab", "level": 1, "episodes": 1})[0] == 400  # one at a time
    s = client.wait(lambda s: not s["record"]["running"], 170, "rx200-record")
    rec = s["record"]
    assert rec["returncode"] == 0, rec["lines"]
    assert (Path(rec["dataset"]) / "meta" / "info.json").exists()
    assert any("1 episodes" in x or "1/1" in x for x in rec["lines"]), rec["lines"]


def test_bad_settings_fail_before_anything_starts(tmp_path):
    from rx200_learn.gui.controller import Controller, GuiConfig, GuiError

    with pytest.raises(GuiError, match="backend"):
        Controller(GuiConfig(backend="moon"))
    with pytest.raises(GuiError, match="positive"):
        Controller(GuiConfig(fps=0))
    out = subprocess.run([sys.executable, "-m", "rx200_learn.scripts.rx200_gui", "--port=0", "--camera_width=500",
                          "--camera_height=500", f"--output_dir={tmp_path}"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 2 and "aspect" in out.stderr, out.stderr


def test_both_panel_backends_are_arm_backends(monkeypatch):
    """The panel's sim and real backends offer the one episode interface (rx200_learn.envs.backend.ArmBackend)
    with the frame-level access on top. On the sim a step is one control step of the episode (1/30 s, to the
    physics step); on the real arm it sends one action and makes its targets the panel's."""
    import rx200_gui_testing

    from rx200_learn.envs.backend import ArmBackend, is_sim
    from rx200_learn.gui.backend import PanelBackend, SimBackend

    monkeypatch.setattr(gui_backend, "REAL_BACKEND", "rx200_gui_testing:FakeRealArm")
    sim, real = SimBackend(width=320, height=180), RealBackend(width=320, height=180)
    try:
        for b in (sim, real):
            assert isinstance(b, ArmBackend) and isinstance(b, PanelBackend)
        assert is_sim(sim) and not is_sim(real)
        obs, info = sim.reset(seed=3)
        assert sim.seed == 3 and set(info) >= {"is_success", "score"}
        t0 = sim.time
        obs, _, _, _, info = sim.step(np.append(sim.joint_positions(), 1.0).astype(np.float32))
        assert sim.time - t0 == pytest.approx(1 / 30, abs=2e-3) and obs["agent_pos"].shape == (6,)
        real.reset(seed=0)
        target = real.joint_positions() + np.array([0.05, 0, 0, 0, 0])
        n = rx200_gui_testing.FakeRealArm.instances[-1].actions
        real.step(np.append(target, 0.0).astype(np.float32))
        assert rx200_gui_testing.FakeRealArm.instances[-1].actions == n + 1
        np.testing.assert_allclose(real.joint_targets(), target, atol=1e-6)
        assert real.gripper_command() == 0.0
    finally:
        sim.close()
        real.close()
