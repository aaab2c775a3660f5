"""Control-panel load benchmark -> JSON: ``--clients`` simultaneous ``GET /api/state`` on loopback while the arm
moves (rx200-gui on the sim, in its own process, calibrated): how many were answered, latency percentiles (ms),
errors, and the machine's load average before and after.

    python benchmarks/panel_load.py --output=benchmarks/results/panel/panel_load.json

Each of ``--rounds`` rounds waits for the arm to be still, sends it to the other of two poses (``POST /api/joints``),
then opens ``--clients`` connections at once (asyncio in one thread, so the client costs little CPU) and sends one
GET on each. A request's latency runs from its connect to the last byte of the answer, so time spent waiting in
the listen backlog counts; answers are parsed after the round, so the client's own work does not delay its reads.
Bounded: every request has ``--timeout_s``, so a run takes at most the panel's start, the calibration and
``rounds x (timeout_s + 60 s for the arm to come to rest)``.
"""

from __future__ import annotations

import asyncio
import json
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from dataclasses import dataclass

from _results import write_result

from rx200_learn.errors import fail, parse_config

POSES_DEG = ([60.0, -20.0, 10.0, 30.0, 0.0], [-60.0, -10.0, 20.0, 40.0, 30.0])  # the arm swings between these
PROG = "benchmarks/panel_load.py"


@dataclass
class PanelLoadConfig:
    """Control-panel load benchmark -> JSON: simultaneous GET /api/state on loopback while the arm moves."""

    output: str = "outputs/benchmarks/panel_load.json"  # the result's JSON file
    clients: int = 200  # simultaneous connections per round (1..1000)
    rounds: int = 3  # rounds, each after a move to the other pose (1..20)
    timeout_s: float = 30.0  # per request, connect to last byte (s, at most 120)
    width: int = 1280  # the panel's camera frames (px), rx200-gui's default
    height: int = 720  # the panel's camera frames (px)
    start_timeout_s: float = 180.0  # how long rx200-gui may take to start (s)


def start_panel(args: PanelLoadConfig, out_dir: str) -> tuple[subprocess.Popen, str]:
    """rx200-gui on the sim on a free loopback port; returns the process and its URL."""
    cmd = [sys.executable, "-m", "rx200_learn.scripts.rx200_gui", "--host=127.0.0.1", "--port=0",
           f"--camera_width={args.width}", f"--camera_height={args.height}", f"--output_dir={out_dir}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    line = [""]
    reader = threading.Thread(target=lambda: line.__setitem__(0, proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(args.start_timeout_s)
    m = re.search(r"open (http://127\.0\.0\.1:\d+)/", line[0])
    if not m:
        proc.kill()
        raise SystemExit(f"rx200-gui did not start within {args.start_timeout_s:.0f} s: {line[0]!r}")
    return proc, m.group(1)


def post(url: str, path: str, body: dict, timeout_s: float) -> dict:
    req = urllib.request.Request(url + path, json.dumps(body).encode(), {"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=timeout_s) as r:
        return json.loads(r.read())


def wait_idle(url: str, timeout_s: float) -> None:
    """Poll the panel until the arm has finished its move (bounded by ``timeout_s``)."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        with urllib.request.urlopen(url + "/api/state", timeout=timeout_s) as r:
            if json.loads(r.read())["busy"] is None:
                return
        time.sleep(0.1)
    raise SystemExit(f"the arm was still moving after {timeout_s:.0f} s")


async def one_get(host: str, port: int, timeout_s: float) -> dict:
    """One GET /api/state on its own connection: latency (ms) and the raw answer, or the error."""
    t0 = time.perf_counter()
    try:
        async with asyncio.timeout(timeout_s):
            reader, writer = await asyncio.open_connection(host, port)
            writer.write(f"GET /api/state HTTP/1.1\r\nHost: {host}:{port}\r\nConnection: close\r\n\r\n".encode())
            await writer.drain()
            raw = await reader.read()
            writer.close()
    except (TimeoutError, OSError) as exc:
        return {"ms": 1000 * (time.perf_counter() - t0), "error": type(exc).__name__}
    return {"ms": 1000 * (time.perf_counter() - t0), "raw": raw}


def judged(r: dict) -> dict:
    """A finished request: its status checked and the state parsed (after the round, so parsing one answer does
    not delay reading the others)."""
    if "raw" not in r:
        return r
    head, _, body = r.pop("raw").partition(b"\r\n\r\n")
    status = int(head.split(b" ", 2)[1]) if head.startswith(b"HTTP/") else 0
    if status != 200:
        return {**r, "error": f"status {status}"}
    return {**r, "busy": json.loads(body)["busy"] is not None, "bytes": len(body)}


async def one_round(host: str, port: int, clients: int, timeout_s: float) -> list[dict]:
    return await asyncio.gather(*(one_get(host, port, timeout_s) for _ in range(clients)))


def percentile(xs: list[float], p: float) -> float:
    """The p-th percentile (0..100) by nearest rank."""
    xs = sorted(xs)
    return xs[max(0, min(len(xs) - 1, round(p / 100 * len(xs) + 0.5) - 1))]


def summary(results: list[dict]) -> dict:
    """Answered count, errors by kind, latency percentiles (ms) of the answered requests."""
    ok = [r["ms"] for r in results if "error" not in r]
    errors: dict[str, int] = {}
    for r in results:
        if "error" in r:
            errors[r["error"]] = errors.get(r["error"], 0) + 1
    out = {"requests": len(results), "answered": len(ok), "errors": errors,
           "answered_while_the_arm_moved": sum(bool(r.get("busy")) for r in results),
           "state_kb": round(max((r.get("bytes", 0) for r in results), default=0) / 1024, 1)}
    if ok:
        out["latency_ms"] = {f"p{p}": round(percentile(ok, p), 1) for p in (50, 90, 99)} | \
            {"max": round(max(ok), 1)}
    return out


def main(argv=None) -> int:
    args = parse_config(PROG, PanelLoadConfig, argv)
    if not (1 <= args.clients <= 1000 and 1 <= args.rounds <= 20 and 0 < args.timeout_s <= 120):
        return fail(PROG, "--clients must be in 1..1000, --rounds in 1..20 and --timeout_s in (0, 120]")
    if args.width < 1 or args.height < 1 or args.start_timeout_s <= 0:
        return fail(PROG, "--width and --height must be >= 1 px and --start_timeout_s > 0")
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="rx200-panel-load-") as tmp:
        proc, url = start_panel(args, tmp)
        host, port = url.removeprefix("http://").rsplit(":", 1)
        try:
            post(url, "/api/calibrate", {}, 60)
            results, t0 = [], time.perf_counter()
            for i in range(args.rounds):
                wait_idle(url, 60)
                post(url, "/api/joints", {"deg": POSES_DEG[i % 2]}, 30)
                results += [judged(r) for r in asyncio.run(one_round(host, int(port), args.clients, args.timeout_s))]
            wall = time.perf_counter() - t0
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(60)
            except subprocess.TimeoutExpired:
                proc.kill()
    result = {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                    "load_average_before": [round(x, 2) for x in load0],
                    "load_average_after": [round(x, 2) for x in os.getloadavg()]},
        "setup": {"clients": args.clients, "rounds": args.rounds, "timeout_s": args.timeout_s,
                  "camera": [args.width, args.height], "backend": "sim", "calibrated": True,
                  "client": "asyncio, one connection per request (Connection: close), same machine"},
        "wall_seconds": round(wall, 2),
        **summary(results),
    }
    write_result(result, args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
