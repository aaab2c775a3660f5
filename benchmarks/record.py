"""Recording benchmark -> JSON: episodes per minute, frames per second and simulated seconds per wall second (and
per CPU second) of the whole rx200-record pipeline (sim + render + expert + video encoding + dataset commits), for
1 and 2 workers, with a breakdown of where the time goes (instrumented 1-worker run) and the same episodes without
a dataset writer.

    MUJOCO_GL=egl python benchmarks/record.py --output=outputs/benchmarks/record.json

Defaults: pick_and_sort level 1, 4 expert episodes (seeds 0..3), 240x320 images (centre-cropped from 16:9),
LeRobot's default AV1 encoder. CPU seconds include worker processes and encoder threads, so "per CPU second" is
the speed per core.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shutil
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from _results import write_result

from rx200_learn.data.record import DatasetConfig, RecordConfig, plan, quiet, record


def _cpu() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def _config(args, root: Path, workers: int) -> RecordConfig:
    return RecordConfig(task=args.task, level=args.level, episodes=args.episodes, seed=args.seed,
                        obs_height=args.height, obs_width=args.width, workers=workers, progress=False,
                        dataset=DatasetConfig(repo_id="local/bench", root=str(root), vcodec=args.vcodec,
                                              preset=args.preset))


def _rates(frames: int, sim_s: float, wall: float, cpu: float, episodes: int) -> dict:
    return {"episodes": episodes, "frames": frames, "sim_seconds": round(sim_s, 2), "wall_seconds": round(wall, 2),
            "cpu_seconds": round(cpu, 2), "episodes_per_minute": round(60 * episodes / wall, 2),
            "frames_per_second": round(frames / wall, 1), "sim_seconds_per_wall_second": round(sim_s / wall, 2),
            "sim_seconds_per_cpu_second": round(sim_s / cpu, 2)}


def pipeline(args, workers: int, tmp: Path) -> dict:
    """The full rx200-record run (process start-up of workers included)."""
    root = tmp / f"w{workers}"
    c0, t0 = _cpu(), time.perf_counter()
    s = record(_config(args, root, workers))
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    recs = s["records"]
    out = _rates(sum(r["frames"] for r in recs), sum(r["sim_seconds"] for r in recs), wall, cpu, len(recs))
    episode_wall = sum(r["wall_seconds"] + r["timing"]["commit_s"] for r in recs)
    out.update(workers=workers, successes=s["successes"], episode_wall_seconds=round(episode_wall, 2),
               sim_seconds_per_episode_wall_second=round(out["sim_seconds"] / episode_wall, 2),
               startup_and_merge_seconds=round(wall - episode_wall / workers, 2),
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


def per_frame_cpu(args, n: int = 300) -> dict:
    """CPU milliseconds per 1/30 s frame of each stage measured alone (process CPU time, so the renderer's and the
    encoder's own threads count): robust to other jobs on the machine, unlike the wall-time breakdown."""
    import av
    import gymnasium as gym
    import numpy as np
    from lerobot.configs import RGBEncoderConfig

    from rx200_learn.envs.registration import env_id

    out = {}
    frames = []
    for pixels in (False, True):
        env = gym.make(env_id(args.task), level=args.level, obs_width=args.width, obs_height=args.height,
                       obs_crop=plan(_config(args, Path(tempfile.mkdtemp()) / "x", 1)).backend.obs_crop,
                       render_pixels=pixels)
        obs, _ = env.reset(seed=args.seed)
        q0 = obs["agent_pos"].copy()
        c0 = _cpu()
        for i in range(n):  # a slow sweep of the waist: the arm moves, the blocks settle
            obs, *_ = env.step(np.append(q0[:5] + [0.002 * i, 0, 0, 0, 0], 1.0).astype(np.float32))
            if pixels:
                frames.append(obs["pixels"]["overhead"])
        out["env_step_without_render" if not pixels else "env_step_with_render"] = 1000 * (_cpu() - c0) / n
        env.close()
    out["observation_render"] = out["env_step_with_render"] - out["env_step_without_render"]
    preset = int(args.preset) if args.preset and args.preset.isdigit() else args.preset
    enc = RGBEncoderConfig(vcodec=args.vcodec, **({} if preset is None else {"preset": preset}))
    path = Path(tempfile.mkdtemp()) / "bench.mp4"
    c0 = _cpu()
    with av.open(str(path), "w") as container:
        stream = container.add_stream(enc.vcodec, 30, options=enc.get_codec_options(as_strings=True))
        stream.width, stream.height, stream.pix_fmt = args.width, args.height, enc.pix_fmt
        for f in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(f, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    out["video_encode"] = 1000 * (_cpu() - c0) / n
    return {k: round(v, 2) for k, v in out.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", default="outputs/benchmarks/record.json")
    ap.add_argument("--task", default="pick_and_sort")
    ap.add_argument("--level", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--vcodec", default="libsvtav1")
    ap.add_argument("--preset", default=None, help="encoder preset (libsvtav1 0..13, h264 ultrafast..)")
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    args = ap.parse_args(argv)
    quiet()
    import lerobot.datasets.lerobot_dataset  # noqa: F401  (imports are not part of the measured runs)

    import scripted_experts.runner  # noqa: F401

    tmp = Path(tempfile.mkdtemp(prefix="rx200-bench-"))
    load0 = os.getloadavg()
    try:
        runs = [pipeline(args, int(w), tmp) for w in args.workers.split(",")]
        result = {
            "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                        "load_average_before": [round(x, 2) for x in load0]},
            "setup": {"task": args.task, "level": args.level, "episodes": args.episodes, "seed": args.seed,
                      "image_hw": [args.height, args.width], "vcodec": args.vcodec, "preset": args.preset,
                      "fps": 30, "source": "expert"},
            "pipeline": runs,
            "speedup_2_vs_1_workers": (round(runs[1]["sim_seconds_per_wall_second"]
                                             / runs[0]["sim_seconds_per_wall_second"], 2) if len(runs) > 1 else None),
            "no_writer_1_worker": no_writer(args),
            "breakdown_1_worker": breakdown(args, tmp),
            "cpu_ms_per_frame_alone": per_frame_cpu(args),
        }
        frames = runs[0]["frames"]
        nw = result["no_writer_1_worker"]
        alone = result["cpu_ms_per_frame_alone"]
        result["cpu_ms_per_frame_1_worker"] = {
            "total": round(1000 * runs[0]["cpu_seconds"] / frames, 2),
            "sim_render_expert (no writer)": round(1000 * nw["cpu_seconds"] / nw["frames"], 2),
            "recording (writer + encoder), by difference": round(
                1000 * (runs[0]["cpu_seconds"] - nw["cpu_seconds"]) / frames, 2),
            "of which video encoding alone": alone["video_encode"],
            "budget for 10x real time": round(1000 / 30 / 10, 2),
        }
        result["machine"]["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    write_result(result, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
