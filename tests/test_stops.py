"""Stop signals reach a child process as the Ctrl-C it knows how to handle (rx200-train's trainer, rx200-dagger's
steps): the parent told to stop by SIGTERM, SIGHUP or Ctrl-C passes SIGINT on and waits for the child's clean-up."""

import signal
import subprocess
import sys
import textwrap
import time

import pytest

CHILD = textwrap.dedent("""
    import pathlib, signal, sys, time
    marker = pathlib.Path(sys.argv[1])
    def on_int(signum, frame):
        if sys.argv[2] == "cleans-up":
            time.sleep(0.3)  # e.g. committing an episode
            marker.write_text("cleaned up after SIGINT")
            sys.exit(3)
    signal.signal(signal.SIGINT, on_int)
    marker.with_suffix(".ready").write_text("")
    time.sleep(60)
""")

PARENT = textwrap.dedent("""
    import sys
    from rx200_learn.stops import run_child
    rc = run_child([sys.executable, "-c", sys.argv[1], sys.argv[2], sys.argv[3]], "probe", grace_s=2.0)
    print("child:", rc, flush=True)
""")


def _run(tmp_path, signals, behaviour):
    marker = tmp_path / "child.txt"
    parent = subprocess.Popen([sys.executable, "-c", PARENT, CHILD, str(marker), behaviour],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not marker.with_suffix(".ready").exists():
        assert parent.poll() is None and time.monotonic() < deadline, parent.communicate()
        time.sleep(0.05)
    for sig in signals:
        parent.send_signal(sig)
        time.sleep(0.05)
    out, err = parent.communicate(timeout=60)
    return parent.returncode, out, err, marker


@pytest.mark.parametrize("signals", [(signal.SIGTERM,), (signal.SIGHUP,), (signal.SIGINT,),
                                     (signal.SIGINT, signal.SIGTERM)], ids=["term", "hup", "int", "int-term"])
def test_a_stopped_parent_passes_sigint_on_and_waits_for_the_childs_clean_up(tmp_path, signals):
    code, out, err, marker = _run(tmp_path, signals, "cleans-up")
    assert code == 0 and "child: None" in out, err
    assert marker.read_text() == "cleaned up after SIGINT"
    assert ("already stopping" in err) == (len(signals) > 1)  # a second signal does not cut the wait short


def test_a_child_that_ignores_the_stop_is_killed_after_the_grace_time(tmp_path):
    t0 = time.monotonic()
    code, out, err, marker = _run(tmp_path, (signal.SIGTERM,), "ignores")
    assert code == 0 and "child: None" in out, err
    assert not marker.exists() and time.monotonic() - t0 < 30


@pytest.mark.parametrize("signals", [(signal.SIGTERM,), (signal.SIGINT, signal.SIGHUP)], ids=["term", "int-hup"])
def test_deferred_holds_stop_signals_back_and_raises_the_first_once_the_block_ends(signals, capsys):
    import os

    from rx200_learn.stops import deferred

    got, done = [], []

    def handler(signum, frame):
        got.append(signum)

    previous = {s: signal.signal(s, handler) for s in signals}
    try:
        with deferred("probe"):
            for s in signals:
                os.kill(os.getpid(), s)
            assert not got  # held back: the block runs to its end
            done.append(True)
        assert got == [signals[0]] and done  # the first one, to the handler in place before
        assert all(signal.getsignal(s) is handler for s in signals)  # put back
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    assert capsys.readouterr().err.count("probe: already stopping") == len(signals)


EARLY = textwrap.dedent("""
    import os, signal, subprocess, sys
    from rx200_learn import stops
    real, made = subprocess.Popen, []
    def popen(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)  # the stop arrives while the child starts
        made.append(real(*args, **kwargs))
        return made[-1]
    stops.subprocess.Popen = popen
    rc = stops.run_child([sys.executable, "-c", "import time; time.sleep(60)"], "probe", grace_s=30.0)
    print("rc", rc, "child", made[0].wait(timeout=30), flush=True)
""")


def test_a_stop_while_the_child_starts_is_passed_on_once_it_exists():
    r = subprocess.run([sys.executable, "-c", EARLY], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.startswith("rc None child -2"), r.stderr[-2000:]  # SIGINT ended it


def test_unhandled_stop_signals_become_ctrl_c_and_a_hosts_handlers_stay():
    from rx200_learn.stops import raise_interrupt, restore, unhandled_as_ctrl_c

    def host(signum, frame):
        pass

    before = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGHUP, host)
        replaced = unhandled_as_ctrl_c()
        assert replaced == {signal.SIGTERM: signal.SIG_DFL}
        assert signal.getsignal(signal.SIGTERM) is raise_interrupt and signal.getsignal(signal.SIGHUP) is host
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGTERM)
        restore(replaced)
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
        signal.signal(signal.SIGHUP, signal.SIG_IGN)  # started under nohup: stays ignored
        assert signal.SIGHUP not in unhandled_as_ctrl_c()
    finally:
        restore(before)
