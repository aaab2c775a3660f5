"""Run one CLI entry point many times, each run in a process of its own, without paying its imports each time.

``Zygote(entry, env)`` starts ``python cli_zygote.py MODULE:FUNC``: a child interpreter that imports the entry
point's module once (with ``env``) and then, per ``run(argv, cwd)``, forks a process that does what
``python -c "import sys; from MODULE import FUNC; sys.exit(FUNC())" ARGV...`` does after its imports (for
``PATH.py:FUNC``, what ``python PATH.py ARGV...`` does when the script ends with ``sys.exit(FUNC())``): ``sys.argv``
set, ``FUNC()`` called, an uncaught exception printed as a traceback (exit 1), ``SystemExit`` turned into the exit
status, the ``atexit`` functions run. Its stdout and stderr are the forked process's own file descriptors 1 and 2,
so what C code writes there is captured too. Each run starts from the freshly imported interpreter, never from the
state an earlier run left.
"""

from __future__ import annotations

import atexit
import importlib
import importlib.util
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path


class Zygote:
    def __init__(self, entry: str, env: dict[str, str], log: Path):
        self.entry, self.log = entry, open(log, "w")  # closed by close()
        self.proc = subprocess.Popen([sys.executable, __file__, entry], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=self.log, text=True, env=env)

    def run(self, argv: list[str], cwd: Path, timeout: float) -> dict:
        """{"returncode": int | None (timed out), "stdout": str, "stderr": str} of one run."""
        self.proc.stdin.write(json.dumps({"argv": argv, "cwd": str(cwd), "timeout": timeout}) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            self.proc.wait(10)
            raise RuntimeError(f"the zygote for {self.entry} ended (exit {self.proc.returncode}): "
                               f"{Path(self.log.name).read_text()[-3000:]}")
        return json.loads(line)

    def close(self) -> None:
        self.proc.stdin.close()
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.proc.stdout.close()
        self.log.close()


def _exit_status(code) -> int:
    """What the interpreter makes of ``SystemExit(code)``."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code & 0xFF
    print(code, file=sys.stderr)
    return 1


def _child(func, argv: list[str], cwd: str, out: str, err: str) -> None:
    os.setpgid(0, 0)  # its own process group: a timeout kills whatever it started too
    os.chdir(cwd)
    for fd, path, flags in ((0, os.devnull, os.O_RDONLY), (1, out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
                            (2, err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)):
        f = os.open(path, flags, 0o600)
        os.dup2(f, fd)
        os.close(f)
    sys.stdin = open(0, closefd=False)  # not the zygote's stream (and whatever it had read ahead of its pipe)
    sys.argv = ["-c", *argv]
    try:
        status = _exit_status(func())
    except SystemExit as exc:
        status = _exit_status(exc.code)
    except BaseException:  # noqa: BLE001 - as the interpreter does with an uncaught exception
        traceback.print_exc()
        status = 1
    try:
        atexit._run_exitfuncs()
    except BaseException:  # noqa: BLE001
        traceback.print_exc()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)


def _entry_point(entry: str):
    """The function ``MODULE:FUNC`` names; ``PATH.py:FUNC`` loads a script as ``python PATH.py`` would (its folder
    first on sys.path), but under its file's stem as the module name, so ``if __name__ == "__main__"`` does not run."""
    module, name = entry.rsplit(":", 1)
    if not module.endswith(".py"):
        return getattr(importlib.import_module(module), name)
    path = Path(module).resolve()
    sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = mod  # dataclasses and draccus look their module up by name
    spec.loader.exec_module(mod)
    return getattr(mod, name)


def _serve(entry: str) -> None:
    replies = os.fdopen(os.dup(1), "w")  # the parent's pipe; what the imports print goes to the log (fd 2)
    os.dup2(2, 1)
    func = _entry_point(entry)
    logs = Path(tempfile.mkdtemp(prefix="cli-zygote-"))
    for line in sys.stdin:  # one case a line, read by the zygote only (its forks read /dev/null)
        case = json.loads(line)
        out, err = logs / "stdout", logs / "stderr"
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            try:
                _child(func, case["argv"], case["cwd"], str(out), str(err))
            finally:
                os._exit(70)
        try:
            os.setpgid(pid, pid)  # as the child does, so that a kill right after the fork finds the group
        except OSError:
            pass
        t_end = time.monotonic() + case["timeout"]
        returncode = None
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                returncode = os.waitstatus_to_exitcode(status)
                break
            if time.monotonic() > t_end:
                os.killpg(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                break
            time.sleep(0.02)
        replies.write(json.dumps({"returncode": returncode, "stdout": out.read_text(errors="replace"),
                                  "stderr": err.read_text(errors="replace")}) + "\n")
        replies.flush()
    for p in logs.iterdir():
        p.unlink()
    logs.rmdir()


def probe() -> int:
    """An entry point for the zygote's own test: ``probe raise|exit MSG|sleep|fd2 TEXT|stdin|cwd``."""
    what, *rest = sys.argv[1:]
    if what == "raise":
        raise ValueError("probe raised")
    if what == "exit":
        sys.exit(rest[0])
    if what == "sleep":
        time.sleep(3600)
    if what == "fd2":
        os.write(2, rest[0].encode())
    if what == "stdin":
        print(repr(sys.stdin.read()))
    if what == "cwd":
        print(os.getcwd())
    atexit.register(print, "atexit ran")
    return 2


if __name__ == "__main__":
    _serve(sys.argv[1])
