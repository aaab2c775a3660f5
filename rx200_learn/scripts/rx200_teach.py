"""rx200-teach: the paper's Teach and Repeat on the real arm.

    rx200-teach --port=/dev/ttyDXL --output=taught.json            # teach: torque off, Enter records a waypoint
    rx200-teach --port=/dev/ttyDXL --repeat=taught.json --cycles=2  # repeat with the motion profile

The work is done in ``rx200_learn.hardware.teach``.
"""

from __future__ import annotations

import json

from rx200_learn.errors import RX200Error, fail, parse_config
from rx200_learn.hardware.motion import Clock
from rx200_learn.hardware.teach import TeachConfig, run


def main(argv=None, robot_factory=None, clock: Clock | None = None, prompt=input) -> int:
    cfg = parse_config("rx200-teach", TeachConfig, argv)
    try:
        report = run(cfg, robot_factory, clock, prompt)
    except RX200Error as e:
        return fail("rx200-teach", e)
    print(json.dumps(report, indent=2))
    return {"taught": 0, "done": 0, "interrupted": 130}.get(report["status"], 1)


if __name__ == "__main__":
    raise SystemExit(main())
