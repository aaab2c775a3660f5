"""Recording benchmark -> JSON: simulated seconds per CPU second (per core) of the whole rx200-record pipeline (sim +
perceived state + renders + expert + video encoding + dataset commits) with LeRobot's default AV1 and with h264, the
limit (the same episodes with no dataset writer), their ratio, 1 vs 2 workers (start-up and merge included), frames
dropped (video frames vs parquet rows), and a per-frame CPU breakdown of each stage measured alone.

    MUJOCO_GL=egl python benchmarks/record.py --output=outputs/benchmarks/record.json
    MUJOCO_GL=egl python benchmarks/record.py --height=96 --width=128 --output=outputs/benchmarks/record_96.json
    MUJOCO_GL=egl python benchmarks/record.py --breakdown=true --output=outputs/benchmarks/record_breakdown.json

Defaults: pick_and_sort level 1, 4 expert episodes (seeds 0..3), 240x320 images (the 4:3 centre of the 16:9
camera). CPU seconds include worker processes and encoder / renderer threads. ``--breakdown=true`` adds an
instrumented 1-worker run (wall time per stage).
"""

from __future__ import annotations

import os
import platform
import resource
import shutil
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from _results import write_result

from rx200_learn.data.record import DatasetConfig, RecordConfig, encoder_preset, plan, quiet, record
from rx200_learn.errors import fail, parse_config

PROG = "benchmarks/record.py"


@dataclass
class RecordBenchConfig:
    """Recording benchmark -> JSON: simulated seconds per CPU second of the whole rx200-record pipeline."""

    output: str = "outputs/benchmarks/record.json"  # the result's JSON file
    task: str = "pick_and_sort"  # the task recorded
    level: int = 1  # its level (1..4)
    episodes: int = 4  # expert episodes per run (seeds seed .. seed + episodes - 1)
    seed: int = 0  # the first episode's seed
    height: int = 240  # observation image height (px)
    width: int = 320  # observation image width (px)
    vcodec: str = "libsvtav1"  # the default codec's figures (LeRobot's: libsvtav1)
    preset: str | None = None  # encoder preset (libsvtav1 0..13, h264 ultrafast..); None: rx200-record's default
    encoder_threads: int | None = None  # threads per video encoder (rx200-record --dataset.encoder_threads)
    breakdown: bool = False  # add an instrumented 1-worker run (wall time per stage)


def _cpu() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def _config(args, root: Path, workers: int, vcodec: str | None = None) -> RecordConfig:
    return RecordConfig(task=args.task, level=args.level, episodes=args.episodes, seed=args.seed,
                        obs_height=args.height, obs_width=args.width, workers=workers, progress=False,
                        dataset=DatasetConfig(repo_id="local/bench", root=str(root), vcodec=vcodec or args.vcodec,
                                              preset=args.preset if vcodec is None else None,
                                              encoder_threads=args.encoder_threads))


def _rates(frames: int, sim_s: float, wall: float, cpu: float, episodes: int) -> dict:
    return {"episodes": episodes, "frames": frames, "sim_seconds": round(sim_s, 2), "wall_seconds": round(wall, 2),
            "cpu_seconds": round(cpu, 2), "episodes_per_minute": round(60 * episodes / wall, 2),
            "frames_per_second": round(frames / wall, 1), "sim_seconds_per_wall_second": round(sim_s / wall, 2),
            "sim_seconds_per_cpu_second": round(sim_s / cpu, 2)}


def frames_dropped(root: Path) -> int:
    """Parquet rows minus video frames (each video file's frame count from its container), over the dataset."""
    import av
    import pyarrow.parquet as pq

    rows = sum(pq.ParquetFile(p).metadata.num_rows for p in root.glob("data/*/*.parquet"))
    frames = 0
    for video in root.glob("videos/*/*/*.mp4"):
        with av.open(str(video)) as c:
            frames += c.streams.video[0].frames
    return rows - frames


def pipeline(args, workers: int, tmp: Path, vcodec: str | None = None) -> dict:
    """The full rx200-record run (process start-up of workers and the merge included)."""
    root = tmp / f"w{workers}-{vcodec or args.vcodec}"
    c0, t0 = _cpu(), time.perf_counter()
    s = record(_config(args, root, workers, vcodec))
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    recs = s["records"]
    out = _rates(sum(r["frames"] for r in recs), sum(r["sim_seconds"] for r in recs), wall, cpu, len(recs))
    episode_wall = sum(r["wall_seconds"] + r["timing"]["commit_s"] for r in recs)
    out.update(workers=workers, vcodec=vcodec or args.vcodec, successes=s["successes"],
               episode_wall_seconds=round(episode_wall, 2),
               startup_and_merge_seconds=round(wall - episode_wall / workers, 2),
               frames_dropped=frames_dropped(root),
               dataset_mb=round(sum(f.stat().st_size for f in root.rglob("*") if f.is_file()) / 2**20, 2))
    shutil.rmtree(root, ignore_errors=True)
    return out


class _Timers:
    """Wall time in SimWorld's physics and renders, split by who called them: the env's step (physics, the
    dataset image) or the expert (its 1280x720 RGB-D looks); instrumented by wrapping the methods."""

    def __init__(self):
        self.t = {"physics": 0.0, "obs_render": 0.0, "expert_renders": 0.0}
        self._in_step = False

    @contextmanager
    def patched(self):
        from rx200_learn.envs.rx200_env import RX200Env
        from rx200_learn.sim.world import SimWorld

        saved = {n: getattr(SimWorld, n) for n in ("step", "render_observation", "render_rgb", "render_depth")}
        env_step = RX200Env.step

        def timed(name, key, only_in_step: bool | None):
            fn = saved[name]

            def wrapper(w, *a, **k):
                t0 = time.perf_counter()
                try:
                    return fn(w, *a, **k)
                finally:
                    if only_in_step is None or only_in_step == self._in_step:
                        self.t[key] += time.perf_counter() - t0
            return wrapper

        def step(env, action):
            self._in_step = True
            try:
                return env_step(env, action)
            finally:
                self._in_step = False

        RX200Env.step = step
        SimWorld.step = timed("step", "physics", True)
        SimWorld.render_observation = timed("render_observation", "obs_render", True)
        SimWorld.render_rgb = timed("render_rgb", "expert_renders", False)
        SimWorld.render_depth = timed("render_depth", "expert_renders", False)
        try:
            yield self
        finally:
            RX200Env.step = env_step
            for n, f in saved.items():
                setattr(SimWorld, n, f)


def breakdown(args, tmp: Path) -> dict:
    """Where the wall time of a 1-worker recording goes (s and % of the total)."""
    timers = _Timers()
    root = tmp / "breakdown"
    with timers.patched():
        t0 = time.perf_counter()
        s = record(_config(args, root, 1))
        wall = time.perf_counter() - t0
    shutil.rmtree(root, ignore_errors=True)
    tm = {k: sum(r["timing"][k] for r in s["records"]) for k in
          ("reset_s", "policy_s", "env_step_s", "write_s", "commit_s")}
    t = timers.t
    parts = {
        "physics (SimWorld.step)": t["physics"],
        "observation render (dataset camera)": t["obs_render"],
        "expert camera renders (1280x720 RGB + depth)": t["expert_renders"],
        "expert planning + detection": tm["policy_s"] - t["expert_renders"],
        "task judging + env overhead": tm["env_step_s"] - t["physics"] - t["obs_render"],
        "add_frame (to the streaming encoder)": tm["write_s"],
        "episode commit (encoder flush, parquet, stats, swap)": tm["commit_s"],
        "episode resets": tm["reset_s"],
    }
    parts["other (staging copies, metadata, start-up)"] = wall - sum(parts.values())
    return {"wall_seconds": round(wall, 2),
            "parts": {k: {"seconds": round(v, 3), "percent": round(100 * v / wall, 1)} for k, v in parts.items()}}


def no_writer(args) -> dict:
    """The same expert episodes, observation rendered, but nothing written: the cost of recording by difference."""
    from rx200_learn.data.episode import run_episode
    from rx200_learn.data.sources import ExpertSource

    p = plan(_config(args, Path(tempfile.mkdtemp()) / "x", 1))
    from rx200_learn.data.backend import make_backend

    env, src = make_backend(p.backend), ExpertSource()
    frames, sim_s = 0, 0.0
    c0, t0 = _cpu(), time.perf_counter()
    for i in range(args.episodes):
        seed = args.seed + i
        r = run_episode(env, lambda s=seed, i=i: src.policy(env, s, i), seed, 30, p.features, lambda f: None)
        frames, sim_s = frames + r.frames, sim_s + r.sim_seconds
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    env.close()
    return _rates(frames, sim_s, wall, cpu, args.episodes)


def _encode_cpu_ms(frames: list, vcodec: str, preset, threads: int | None = None, quality: dict | None = None
                   ) -> float:
    """CPU ms per frame to encode ``frames`` as the recorder's encoder thread does (its settings, no statistics);
    ``quality``, when given, receives the file's size (KiB) and the decoded frames' mean absolute error (0..255)."""
    import av
    from lerobot.configs import RGBEncoderConfig

    from rx200_learn.data.video import video_frame

    enc = RGBEncoderConfig(vcodec=vcodec, **({} if preset is None else {"preset": preset}))
    path = Path(tempfile.mkdtemp()) / "bench.mp4"
    c0 = _cpu()
    with av.open(str(path), "w") as container:
        stream = container.add_stream(enc.vcodec, 30, options=enc.get_codec_options(threads, as_strings=True))
        stream.height, stream.width = frames[0].shape[:2]
        stream.pix_fmt = enc.pix_fmt
        for i, f in enumerate(frames):
            for packet in stream.encode(video_frame(f, i, 30)):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    ms = 1000 * (_cpu() - c0) / len(frames)
    if quality is not None:
        import numpy as np

        with av.open(str(path)) as c:
            decoded = [f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])]
        quality.update(kib=round(path.stat().st_size / 1024, 1), mean_abs_error=round(float(np.mean(
            [np.abs(d.astype(np.int16) - f).mean() for d, f in zip(decoded, frames, strict=True)])), 2))
    shutil.rmtree(path.parent, ignore_errors=True)
    return ms


def per_frame_cpu(args, n: int = 300) -> dict:
    """CPU milliseconds per 1/30 s frame of each stage measured alone (process CPU time, so the renderer's and the
    encoder's own threads count): the env's step with the simulator's truth as environment_state and no image
    (physics + judging), with the perceived state (+ its 640x360 RGB-D frames every 6th step and tracking), with the
    observation image too; then the video encoders on those images."""
    import gymnasium as gym
    import numpy as np

    from rx200_learn.envs.registration import env_id

    out, frames = {}, []
    crop = plan(_config(args, Path(tempfile.mkdtemp()) / "x", 1)).backend.obs_crop
    for name, env_state, pixels in (("env_step_truth_no_image", "truth", False),
                                    ("env_step_perceived_no_image", "perceived", False),
                                    ("env_step_perceived_with_image", "perceived", True)):
        env = gym.make(env_id(args.task), level=args.level, obs_width=args.width, obs_height=args.height,
                       obs_crop=crop, render_pixels=pixels, env_state=env_state)
        obs, _ = env.reset(seed=args.seed)
        q0 = obs["agent_pos"].copy()
        c0 = _cpu()
        for i in range(n):  # a slow sweep of the waist: the arm moves, the blocks settle
            obs, *_ = env.step(np.append(q0[:5] + [0.002 * i, 0, 0, 0, 0], 1.0).astype(np.float32))
            if pixels:
                frames.append(obs["pixels"]["overhead"])
        out[name] = 1000 * (_cpu() - c0) / n
        env.close()
    out["perceived_state"] = out["env_step_perceived_no_image"] - out["env_step_truth_no_image"]
    out["observation_image"] = out["env_step_perceived_with_image"] - out["env_step_perceived_no_image"]
    out[f"video_encode_{args.vcodec}"] = _encode_cpu_ms(frames, args.vcodec, encoder_preset(args.vcodec, args.preset),
                                                        args.encoder_threads)
    out["video_encode_h264"] = _encode_cpu_ms(frames, "h264", encoder_preset("h264", None), args.encoder_threads)
    out = {k: round(v, 2) for k, v in out.items()}
    presets = {}
    for preset in ("medium", "veryfast", "ultrafast"):  # x264's default, the recorder's, the fastest
        q = {}
        presets[preset] = {"cpu_ms": round(_encode_cpu_ms(frames, "h264", preset, args.encoder_threads, q), 2), **q}
    out["h264_presets"] = presets
    return out


def render_cpu(args, n: int = 200) -> dict:
    """CPU ms per render, after a reset of the task (arm and blocks in view): the observation image rendered
    directly at its 4:3 size, the same by a 16:9 render cropped, a raw mujoco.Renderer of the same model and size,
    and the perceived state's 640x360 RGB-D frame from one render vs a colour and a depth render."""
    import mujoco
    import numpy as np

    from rx200_learn.sim.world import SimConfig, SimWorld
    from rx200_learn.tasks.registry import make_task
    from rx200_learn.vision.object_state import STREAM_SIZE

    crop = plan(_config(args, Path(tempfile.mkdtemp()) / "x", 1)).backend.obs_crop
    w = SimWorld(SimConfig(obs_width=args.width, obs_height=args.height, obs_crop=crop))
    w.reset(make_task(args.task, args.level).sample_episode(np.random.default_rng(args.seed)).layout, seed=args.seed)
    raw = mujoco.Renderer(w.model, args.height, args.width)

    def raw_render():
        raw.update_scene(w.data, camera=w._cam_id)
        return raw.render()

    rng = np.random.default_rng(0)
    cases = {"observation_direct": w.render_observation, "observation_render_and_crop": w.render_observation_cropped,
             "raw_mujoco_renderer_same_size": raw_render,
             "perceived_rgbd_one_render": lambda: w.render_rgbd(*STREAM_SIZE, rng=rng),
             "perceived_rgb_then_depth_render": lambda: (w.render_rgb(*STREAM_SIZE),
                                                         w.render_depth(*STREAM_SIZE, rng=rng))}
    out = {}
    for name, fn in cases.items():
        fn()
        c0 = _cpu()
        for _ in range(n):
            fn()
        out[name] = round(1000 * (_cpu() - c0) / n, 2)
    raw.close()
    w.close()
    return out


def main(argv=None) -> int:
    args = parse_config(PROG, RecordBenchConfig, argv)
    from rx200_learn.tasks.base import LEVELS
    from rx200_learn.tasks.registry import task_names

    if args.task not in task_names():
        return fail(PROG, f"--task={args.task}: unknown task; choose one of {', '.join(task_names())}")
    if args.level not in LEVELS or args.episodes < 1 or args.height < 1 or args.width < 1:
        return fail(PROG, f"--level must be one of {', '.join(map(str, LEVELS))}, --episodes >= 1 and --height, "
                          "--width >= 1 px")
    if args.encoder_threads is not None and args.encoder_threads < 1:
        return fail(PROG, f"--encoder_threads must be >= 1 (left out: the codec decides), got {args.encoder_threads}")
    quiet()
    import lerobot.datasets.lerobot_dataset  # noqa: F401  (imports are not part of the measured runs)

    import scripted_experts.runner  # noqa: F401

    tmp = Path(tempfile.mkdtemp(prefix="rx200-bench-"))
    load0 = os.getloadavg()
    try:
        two = pipeline(args, 2, tmp)  # first: workers fork only from a process that has not rendered (as the CLI)
        one = pipeline(args, 1, tmp)
        h264 = pipeline(args, 1, tmp, "h264")
        limit = no_writer(args)
        alone = per_frame_cpu(args)
        result = {
            "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                        "load_average_before": [round(x, 2) for x in load0]},
            "setup": {"task": args.task, "level": args.level, "episodes": args.episodes, "seed": args.seed,
                      "vcodec": args.vcodec, "preset": args.preset, "h264_preset": encoder_preset("h264", None),
                      "encoder_threads": args.encoder_threads,
                      "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"), "fps": 30, "source": "expert",
                      "env_state": "perceived"},
            "height": args.height, "width": args.width,
            "sim_s_per_cpu_s": one["sim_seconds_per_cpu_second"],
            "sim_s_per_cpu_s_h264": h264["sim_seconds_per_cpu_second"],
            "limit_sim_s_per_cpu_s": limit["sim_seconds_per_cpu_second"],
            "ratio_to_limit": round(one["sim_seconds_per_cpu_second"] / limit["sim_seconds_per_cpu_second"], 3),
            "ratio_to_limit_h264": round(h264["sim_seconds_per_cpu_second"] / limit["sim_seconds_per_cpu_second"], 3),
            "workers_speedup": round(two["sim_seconds_per_wall_second"] / one["sim_seconds_per_wall_second"], 2),
            "frames_dropped": one["frames_dropped"] + h264["frames_dropped"] + two["frames_dropped"],
            "pipeline": [one, h264, two],
            "no_writer_1_worker": limit,
            "cpu_ms_per_frame": {
                "recording_1_worker": round(1000 * one["cpu_seconds"] / one["frames"], 2),
                "recording_1_worker_h264": round(1000 * h264["cpu_seconds"] / h264["frames"], 2),
                "no_writer (sim, perceived state, image, expert)": round(1000 * limit["cpu_seconds"]
                                                                         / limit["frames"], 2),
                "writer, by difference": round(1000 * (one["cpu_seconds"] / one["frames"]
                                                       - limit["cpu_seconds"] / limit["frames"]), 2),
                "writer h264, by difference": round(1000 * (h264["cpu_seconds"] / h264["frames"]
                                                            - limit["cpu_seconds"] / limit["frames"]), 2),
                "stages_alone": alone,
                "budget for 4 sim s per CPU s": round(1000 / 30 / 4, 2),
            },
            "render_cpu_ms": render_cpu(args),
        }
        if args.breakdown:
            result["breakdown_1_worker"] = breakdown(args, tmp)
        result["machine"]["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    write_result(result, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
