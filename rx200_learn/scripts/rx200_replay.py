"""rx200-replay: replay one recorded episode's actions on the real arm, safely (or in the sim first).

    rx200-replay --dataset.root=DIR --episode=K --backend=real --port=/dev/ttyDXL [--velocity_scale=0.5]
    rx200-replay --dataset.root=DIR --episode=K --dry_run=true      # the sim only: recorded vs reached joints

The work is done in ``rx200_learn.hardware.replay``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rx200_learn.errors import RX200Error, fail, parse_config
from rx200_learn.hardware.motion import Clock
from rx200_learn.hardware.replay import ReplayConfig, run


def main(argv=None, robot_factory=None, clock: Clock | None = None, on_frame=None) -> int:
    cfg = parse_config("rx200-replay", ReplayConfig, argv)
    try:
        report = run(cfg, robot_factory, clock, on_frame)
    except RX200Error as e:  # refused (unsafe episode, bad arguments, no calibration): nothing has moved
        return fail("rx200-replay", e)
    text = json.dumps(report, indent=2)
    if cfg.output:
        Path(cfg.output).write_text(text)
    print(text)
    status = report.get("status", "done")
    if status != "done" and "stop" in report:
        print(f"rx200-replay: {report['message']}; {report['stop']['message']}", file=sys.stderr)
    return {"done": 0, "interrupted": 130}.get(status, 1)


if __name__ == "__main__":
    raise SystemExit(main())
