"""rx200-record: record demonstration episodes into a LeRobotDataset v3.

    rx200-record --source.type=expert --task=pick_and_sort --level=1 --episodes=50 --seed=0 \\
        --dataset.repo_id=local/NAME --dataset.root=DIR [--workers=2 | --ray_address=HOST:PORT] [--resume=true]

The work is done in ``rx200_learn.data.record``.
"""

from __future__ import annotations

import errno
import sys

from rx200_learn.data.record import RecordConfig, quiet, record, summary_line
from rx200_learn.errors import RX200Error, fail, parse_config


def _default_source(argv: list[str]) -> list[str]:
    """``--source.X=...`` without ``--source.type`` means the default source (expert), as draccus needs it named."""
    named = any(a.startswith("--source.type=") or a == "--source.type" for a in argv)
    if not named and any(a.startswith("--source.") for a in argv):
        return ["--source.type=expert", *argv]
    return argv


def main(argv=None, clock=None) -> int:
    """Exit code: 0 done, 130 stopped (Ctrl-C, SIGTERM, SIGHUP), 2 an error (a bad argument, the arm, a full disk).
    ``clock``: the real arm's time and sleep (``rx200_learn.hardware.motion.Clock``; the tests pass a virtual one)."""
    quiet()
    cfg = parse_config("rx200-record", RecordConfig, _default_source(sys.argv[1:] if argv is None else list(argv)))
    try:
        s = record(cfg, clock)
    except RX200Error as exc:
        return fail("rx200-record", exc)
    except OSError as exc:
        if exc.errno != errno.ENOSPC:
            raise
        return fail("rx200-record", f"no space left on the disk ({exc}). Every committed episode is kept in "
                    f"{cfg.dataset.root} and finished shards in {cfg.dataset.root}.rx200-work; free some space and "
                    f"run the same command with --resume=true to merge them and record the seeds still missing")
    print(summary_line(s))
    if s["interrupted"]:
        print("interrupted: every finished episode is in the dataset; --resume=true continues", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
