"""rx200-record with the expert: LeRobot loading, features, records, determinism, failures, replay, bad args."""

import json

import numpy as np
import pytest
from data_helpers import load, small_config, table

from rx200_learn.data.merge import file_count
from rx200_learn.data.record import plan, record
from rx200_learn.data.sources import ReplaySourceConfig
from rx200_learn.data.store import read_records
from rx200_learn.errors import ConfigError
from rx200_learn.schema import ACTION_KEY, ACTION_NAMES, ENV_STATE_KEY, IMAGE_KEY, STATE_KEY, TRUTH_KEY
from rx200_learn.scripts.rx200_dataset_info import main as info_main
from rx200_learn.scripts.rx200_record import main as record_main


def _frames(ds, episode: int) -> np.ndarray:
    """Decoded overhead frames (T, 3, H, W) uint8 of one episode."""
    lo, hi = int(ds.meta.episodes[episode]["dataset_from_index"]), int(ds.meta.episodes[episode]["dataset_to_index"])
    return np.stack([(ds[i][IMAGE_KEY].numpy() * 255).round().astype(np.uint8) for i in range(lo, hi)])


def test_dataset_loads_with_lerobot_and_has_the_issue_features(recorded):
    root, summary = recorded
    assert summary["successes"] == summary["kept"] == summary["episodes_in_dataset"] == 2
    ds = load(root)
    m = ds.meta
    assert (m.fps, m.robot_type, ds.num_episodes) == (30, "rx200", 2)
    f = m.features
    assert f[STATE_KEY]["names"] == f[ACTION_KEY]["names"] == list(ACTION_NAMES) == [
        "waist.pos", "shoulder.pos", "elbow.pos", "wrist_angle.pos", "wrist_rotate.pos", "gripper.pos"]
    assert f[IMAGE_KEY]["dtype"] == "video" and tuple(f[IMAGE_KEY]["shape"]) == (36, 64, 3)
    for k in ("next.reward", "next.done", "next.success", ENV_STATE_KEY):
        assert k in f
    item = ds[0]
    assert item[IMAGE_KEY].shape == (3, 36, 64) and item["task"].startswith("pick up the large")
    t = table(root)
    for ep in (0, 1):
        e = t[t.episode_index == ep]
        assert e["next.done"].tolist() == [False] * (len(e) - 1) + [True]  # done on the last frame only
        assert bool(e["next.success"].iloc[-1]) and not bool(e["next.success"].iloc[0])
        assert 100 < len(e) < 400  # ~7 s at 30 fps
        solved = e["next.success"].to_numpy(bool)
        first = int(np.argmax(solved))  # the frame whose step solved the task, then 1 s more (the release)
        assert solved[first:].all() and len(e) - first == 31
        assert np.stack(e["action"])[first:, 5].min() > 0.5  # the gripper stays open after the release
    recs = [json.loads(x) for x in (root / "meta" / "rx200_episodes.jsonl").read_text().splitlines()]
    assert [(r["episode_index"], r["seed"], r["task"], r["level"], r["success"], r["source"]) for r in recs] == [
        (0, 0, "click_to_grab", 1, True, "expert"), (1, 1, "click_to_grab", 1, True, "expert")]
    assert recs[0]["package_version"] and recs[0]["frames"] == int((t.episode_index == 0).sum())
    assert file_count(root) == 1  # the per-episode commits were packed at the end (--dataset.compact)
    runs = json.loads((root / "meta" / "rx200_recording.json").read_text())["runs"]
    assert runs[-1]["config"]["task"] == "click_to_grab" and runs[-1]["added"] == 2


def test_dataset_info_cli(recorded, capsys):
    root, _ = recorded
    assert info_main([f"--dataset.root={root}"]) == 0
    out = capsys.readouterr().out
    assert "2 episodes" in out and "| 1 | 1 | click_to_grab | 1 | expert | True |" in out
    assert info_main([f"--dataset.root={root}", "--json=true"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"][1]["seed"] == 1
    assert info_main([f"--dataset.root={root / 'nope'}"]) == 2


def test_same_seed_gives_identical_actions_states_and_images(recorded, tmp_path):
    root, _ = recorded
    again = tmp_path / "again"
    record(small_config(again, episodes=1, seed=1))
    a, b = table(root), table(again)
    a = a[a.episode_index == 1].reset_index(drop=True)
    for k in (ACTION_KEY, STATE_KEY, ENV_STATE_KEY, "next.reward"):
        np.testing.assert_array_equal(np.stack(a[k]), np.stack(b[k]))
    np.testing.assert_array_equal(_frames(load(root), 1), _frames(load(again), 0))


def test_replay_source_reproduces_an_episode(recorded, tmp_path):
    root, _ = recorded
    out = tmp_path / "replay"
    s = record(small_config(out, episodes=1, seed=99, source=ReplaySourceConfig(root=str(root), episode=1)))
    assert s["kept"] == 1 and s["records"][0]["seed"] == 1  # the replayed episode's seed, not --seed
    a, b = table(root), table(out)
    a = a[a.episode_index == 1].reset_index(drop=True)
    assert len(a) == len(b)
    for k in (ACTION_KEY, STATE_KEY, TRUTH_KEY):
        np.testing.assert_array_equal(np.stack(a[k]), np.stack(b[k]))
    # the replay draws the camera's depth noise anew: the perceived state agrees to the detector's noise
    np.testing.assert_allclose(np.stack(a[ENV_STATE_KEY]), np.stack(b[ENV_STATE_KEY]), atol=3.0)
    assert b.iloc[-1]["next.success"]


def test_failures_are_dropped_or_kept_apart(tmp_path):
    # 2 s is too short for the expert: every episode fails at the time limit
    s = record(small_config(tmp_path / "drop", episodes=1, episode_seconds=2.0))
    assert (s["dropped"], s["kept"], s["episodes_in_dataset"]) == (1, 0, 0)
    assert "from the place point" in s["records"][0]["reason"] and not (tmp_path / "drop").exists()
    s = record(small_config(tmp_path / "keep", episodes=1, episode_seconds=2.0, keep_failures=True))
    assert s["to_failures"] == 1 and not (tmp_path / "keep").exists()
    fails = load(tmp_path / "keep-failures", "local/test-failures")
    assert fails.num_episodes == 1 and len(fails) == 60
    rec = json.loads((tmp_path / "keep-failures" / "meta" / "rx200_episodes.jsonl").read_text())
    assert rec["success"] is False and rec["replayed_success"] is False


@pytest.mark.parametrize("change, message", [
    ({"task": "juggle"}, "unknown task 'juggle'"),
    ({"level": 5}, "--level must be one of"),
    ({"episodes": 0}, "--episodes must be >= 1"),
    ({"obs_height": 100, "obs_width": 400}, "centre crop needs width"),
    ({"backend": "moon"}, "--backend must be one of"),
    ({"dataset": {"vcodec": "mjpeg"}}, "--dataset.vcodec"),
    ({"dataset": {"encoder_threads": 0}}, "--dataset.encoder_threads must be a whole number >= 1"),
    ({"post_success_seconds": -1.0}, "--post_success_seconds must be >= 0"),
])
def test_bad_arguments_fail_before_any_work(tmp_path, change, message):
    with pytest.raises(ConfigError, match=message):
        plan(small_config(tmp_path / "ds", **change))
    assert not any(tmp_path.iterdir())


def test_a_full_disk_is_a_clear_error_that_says_how_to_go_on(tmp_path, capsys, monkeypatch):
    import errno

    from rx200_learn.scripts import rx200_record

    def full(cfg, clock):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(rx200_record, "record", full)
    assert record_main(["--task=click_to_grab", f"--dataset.root={tmp_path / 'ds'}"]) == 2
    err = capsys.readouterr().err
    assert "no space left" in err and "--resume=true" in err and "Traceback" not in err
    monkeypatch.setattr(rx200_record, "record", lambda cfg, clock: (_ for _ in ()).throw(OSError(errno.EIO, "io")))
    with pytest.raises(OSError, match="io"):  # other OS errors are not dressed up as a full disk
        record_main(["--task=click_to_grab", f"--dataset.root={tmp_path / 'ds'}"])


def test_existing_or_unwritable_root_is_refused(tmp_path, capsys):
    (tmp_path / "ds").mkdir()
    args = ["--task=click_to_grab", f"--dataset.root={tmp_path / 'ds'}"]
    assert record_main(args) == 2
    assert "already exists; pass --resume=true" in capsys.readouterr().err
    locked = tmp_path / "ro"
    locked.mkdir(mode=0o500)
    try:
        import os

        if os.geteuid() == 0:  # root writes anywhere: point at a path under a file instead
            (tmp_path / "file").write_text("x")
            target = tmp_path / "file" / "ds"
        else:
            target = locked / "ds"
        with pytest.raises(ConfigError, match="cannot write under"):
            plan(small_config(target))
    finally:
        locked.chmod(0o700)


def test_depth_is_recorded_as_a_lossless_depth_video(tmp_path):
    import gymnasium as gym

    from rx200_learn.envs.registration import env_id
    from rx200_learn.schema import DEPTH_KEY

    root = tmp_path / "depth"
    s = record(small_config(root, episodes=1, episode_seconds=0.5, keep_failures=True,
                            dataset={"include_depth": True}))
    ds = load(root if s["kept"] else tmp_path / "depth-failures", "local/test" + ("" if s["kept"] else "-failures"))
    assert ds.meta.features[DEPTH_KEY]["info"]["is_depth_map"] and DEPTH_KEY in ds.meta.depth_keys
    got = ds[0][DEPTH_KEY].numpy()[0]  # mm
    env = gym.make(env_id("click_to_grab"), obs_width=64, obs_height=36, include_depth=True)
    try:
        want = env.reset(seed=0)[0]["depth"]["overhead"][..., 0].astype(float)
    finally:
        env.close()
    valid = want > 0
    assert np.median(np.abs(got[valid] - want[valid])) < 5.0  # mm, through the 12-bit log quantizer


def test_the_recorder_encodes_h264_veryfast_unless_told(tmp_path, monkeypatch):
    """rx200-record's h264 preset is veryfast (x264's medium costs ~1.8x the CPU for the same error); a given
    --dataset.preset wins; libsvtav1 keeps LeRobot's."""
    from rx200_learn.data import video
    from rx200_learn.data.record import encoder_preset

    assert (encoder_preset("h264", "ultrafast"), encoder_preset("libsvtav1", None), encoder_preset("libsvtav1", "8")
            ) == ("ultrafast", None, 8)
    opened = []
    init = video._RGBEncoderThread.__init__

    def spy(self, *args, **kw):
        init(self, *args, **kw)
        opened.append(self.video_encoder.get_codec_options(self.encoder_threads, as_strings=True))

    monkeypatch.setattr(video._RGBEncoderThread, "__init__", spy)
    record(small_config(tmp_path / "ds", episodes=1, episode_seconds=0.3, keep_failures=True,
                        dataset={"vcodec": "h264"}))
    assert opened and {o.get("preset") for o in opened} == {"veryfast"}, opened


def test_real_backend_that_cannot_be_imported_is_a_clear_error(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "rx200_learn.hardware.backend", None)  # import fails
    with pytest.raises(ConfigError, match="--backend=real needs rx200_learn.hardware.backend:RealArmBackend"):
        plan(small_config(tmp_path / "ds", backend="real"))
    with pytest.raises(ConfigError, match="keep_failures=true needs --backend=sim"):
        plan(small_config(tmp_path / "ds", backend="real", keep_failures=True))
    assert not any(tmp_path.iterdir())


def test_resume_adds_the_missing_seeds_to_a_compacted_dataset(recorded, tmp_path):
    import pandas as pd

    root = tmp_path / "res"
    record(small_config(root, episodes=1))
    s = record(small_config(root, episodes=2, resume=True))
    assert (s["attempted"], s["episodes_in_dataset"]) == (1, 2)  # seed 0 was there; only seed 1 recorded
    assert [r["seed"] for r in read_records(root)] == [0, 1]
    assert load(root).num_episodes == 2 and file_count(root) == 1
    meta = pd.read_parquet(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    assert meta["meta/episodes/file_index"].tolist() == [0, 0]  # each row names the file it is in
    a, b = table(recorded[0]), table(root)
    np.testing.assert_array_equal(np.stack(a[ACTION_KEY]), np.stack(b[ACTION_KEY]))


def test_a_long_recording_packs_its_files_as_it_goes(recorded, tmp_path, monkeypatch):
    """Every commit re-reads the dataset's files, so a store is packed each COMPACT_EVERY files (here 2)."""
    from rx200_learn.data import merge
    from rx200_learn.data import record as rec_mod

    packs = []
    real = merge.compact
    monkeypatch.setattr(rec_mod, "COMPACT_EVERY", 2)
    monkeypatch.setattr(merge, "compact", lambda root, *a: packs.append(file_count(root)) or real(root, *a))
    root = tmp_path / "long"
    s = record(small_config(root, episodes=2, dataset={"compact": True}))
    assert s["episodes_in_dataset"] == 2 and packs[0] == 2  # packed after the 2nd commit, before the end
    assert file_count(root) == 1 and load(root).num_episodes == 2
    np.testing.assert_array_equal(np.stack(table(recorded[0])[ACTION_KEY]), np.stack(table(root)[ACTION_KEY]))


def test_resuming_with_the_other_kind_of_environment_state_is_refused(recorded):
    root, _ = recorded  # perceived (the default)
    with pytest.raises(ConfigError, match="holds the perceived object state.*--env_state=perceived"):
        plan(small_config(root, resume=True, env_state="truth"))
    with pytest.raises(ConfigError, match="--env_state must be one of"):
        plan(small_config(root.parent / "new", env_state="oracle"))


def test_merging_datasets_of_both_kinds_is_refused(recorded, recorded_truth):
    from rx200_learn.data.merge import check_same_env_state

    check_same_env_state([recorded[0], recorded[0]])
    with pytest.raises(ConfigError, match=r"environment_state differs: .*\(perceived\), .*\(truth\)"):
        check_same_env_state([recorded[0], recorded_truth[0]])


def test_a_recording_keeps_the_truth_beside_the_perceived_state(recorded, recorded_truth):
    perceived, truth = table(recorded[0]), table(recorded_truth[0])
    info = json.loads((recorded[0] / "meta" / "info.json").read_text())["features"]
    assert info[ENV_STATE_KEY]["names"][80:85] == ["goal0", "goal1", "goal2", "goal3", "block0.seen"]
    assert info[TRUTH_KEY]["names"] == json.loads((recorded_truth[0] / "meta" / "info.json").read_text())[
        "features"][ENV_STATE_KEY]["names"]
    assert TRUTH_KEY not in truth.columns
    # the same seeds: the expert acts the same whatever env_state is (the env's camera has its own noise stream),
    # so the truth column of the one is the environment_state of the other, to the bit
    np.testing.assert_array_equal(np.stack(perceived[TRUTH_KEY]), np.stack(truth[ENV_STATE_KEY]))
    env, tru = np.stack(perceived[ENV_STATE_KEY]), np.stack(perceived[TRUTH_KEY])
    seen = env[:, 85] > 0.5  # slot 0 seen at the last look
    assert seen.mean() > 0.3
    assert np.abs(env[seen, :3] - tru[seen, :3]).max() < 3.0  # the one cube, seen by the camera (mm)
    np.testing.assert_allclose(env[:, 80:84], tru[:, 80:84], atol=3.0)  # the goal, located through the camera


def test_a_realism_recording_says_so_and_refuses_the_other_camera(recorded, tmp_path, capsys):
    """--realism=true through two workers: every record says the workers' envs had the profile, the recording json
    too; resuming or merging with the ideal camera is refused before anything changes; the real arm refuses it."""
    from rx200_learn.data.merge import check_same_camera

    root = tmp_path / "realism"
    s = record(small_config(root, episodes=2, realism=True, workers=2))
    assert s["episodes_in_dataset"] == s["kept"] == 2
    assert [r["realism"] for r in read_records(root)] == [True, True]
    assert [r["realism"] for r in read_records(recorded[0])] == [False, False]
    runs = json.loads((root / "meta" / "rx200_recording.json").read_text())["runs"]
    assert runs[-1]["config"]["realism"] is True
    before = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    args = ["--task=click_to_grab", "--level=1", "--obs_height=36", "--obs_width=64", "--episodes=3",
            "--progress=false", f"--dataset.root={root}", "--dataset.repo_id=local/test", "--resume=true"]
    assert record_main([*args, "--realism=false"]) == 2
    assert "was recorded with --realism=true" in capsys.readouterr().err
    assert {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()} == before
    assert not (tmp_path / "realism.rx200-work").exists()
    with pytest.raises(ConfigError, match=r"recorded with the ideal camera \(--realism=false\); resume with "
                                          r"--realism=false"):
        plan(small_config(recorded[0], resume=True, realism=True))
    check_same_camera([root, root])
    with pytest.raises(ConfigError, match=r"with and without the realism camera: .*\(ideal camera\), .*\(realism\)"):
        check_same_camera([recorded[0], root])
    with pytest.raises(ConfigError, match="--backend=real records the real camera itself"):
        plan(small_config(tmp_path / "real", backend="real", realism=True))
    assert not (tmp_path / "real").exists()


def test_workers_fork_only_from_a_process_without_a_gl_display_or_other_threads():
    import subprocess
    import sys

    code = ("import os, threading; os.environ['MUJOCO_GL'] = 'egl'\n"
            "from rx200_learn.data.record import _start_method\n"
            "print(_start_method())\n"
            "t = threading.Thread(target=threading.Event().wait, args=(2,), daemon=True); t.start()\n"
            "print(_start_method())\n"
            "t.join()\n"
            "from rx200_learn.sim.world import SimWorld\n"
            "w = SimWorld(); w.render_rgb(64, 36); w.close()\n"
            "print(_start_method())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.split() == ["fork", "spawn", "spawn"]
