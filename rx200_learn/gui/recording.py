"""Record expert episodes to a LeRobot dataset from the panel: ``rx200-record`` (rx200_learn.data) in its own
process, so recording never slows the panel's arm loop; its progress lines are shown on the page."""

from __future__ import annotations

import importlib.util
import io
import re
import shutil
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

from rx200_learn.errors import RX200Error


def record_command() -> list[str] | None:
    """The rx200-record command line prefix, or None when rx200_learn.data or its CLI is not installed."""
    if importlib.util.find_spec("rx200_learn.data") is None:
        return None
    exe = Path(sys.executable).with_name("rx200-record")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("rx200-record")
    return [found] if found else None


class Recorder:
    """One rx200-record run at a time, writing under ``root``/<task>_L<level>_s<seed>_<time>."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self._proc: subprocess.Popen | None = None
        self._lines: deque = deque(maxlen=20)
        self._dataset = ""
        self._started = 0.0
        self._lock = threading.Lock()

    def status(self) -> dict:
        cmd = record_command()
        with self._lock:
            p = self._proc
            running = p is not None and p.poll() is None
            d = {"available": cmd is not None, "running": running, "dataset": self._dataset,
                 "lines": list(self._lines), "returncode": None if p is None or running else p.returncode}
        if cmd is None:
            d["reason"] = ("rx200-record is not installed here (rx200_learn.data, the datasets work); "
                           "recording is disabled")
        return d

    def start(self, task: str, level: int, seed: int, episodes: int) -> dict:
        cmd = record_command()
        if cmd is None:
            raise RX200Error(self.status()["reason"])
        with self._lock:
            if self._proc is not None and self._proc.poll() is None:
                raise RX200Error(f"a recording is already running ({self._dataset}); wait for it to finish")
            name = f"{task}_L{level}_s{seed}_{time.strftime('%Y%m%d_%H%M%S')}"
            root = self.root / name
            args = cmd + ["--source.type=expert", f"--task={task}", f"--level={level}", f"--episodes={episodes}",
                          f"--seed={seed}", f"--dataset.repo_id=local/{name}", f"--dataset.root={root}"]
            self.root.mkdir(parents=True, exist_ok=True)
            self._proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
            self._dataset, self._started = str(root), time.monotonic()
            self._lines.clear()
            self._lines.append(" ".join(args))
        threading.Thread(target=self._pump, args=(self._proc,), daemon=True).start()
        return {"dataset": str(root), "command": args}

    def _pump(self, proc: subprocess.Popen) -> None:
        buf, redraw = "", False
        out = io.TextIOWrapper(proc.stdout, encoding="utf-8", errors="replace", newline="")  # keeps tqdm's \r
        while True:
            ch = out.read(1)
            if ch and ch not in "\r\n":
                buf += ch
                continue
            line = re.sub(r"\x1b\[[0-9;]*[A-Za-z]", "", buf).strip()
            if line:
                with self._lock:
                    if redraw and self._lines:  # tqdm redraws its bar after a \r: replace, do not append
                        self._lines[-1] = line
                    else:
                        self._lines.append(line)
                redraw = ch == "\r"
            buf = ""
            if not ch:
                break
        proc.wait()

    def stop(self) -> None:
        with self._lock:
            p = self._proc
        if p is not None and p.poll() is None:
            p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
