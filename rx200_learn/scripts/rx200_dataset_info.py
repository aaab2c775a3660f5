"""rx200-dataset-info DIR [--json] [--verify]: what a recorded dataset holds (LeRobot info + rx200 episode records).

    rx200-dataset-info datasets/rx200_sample
    rx200-dataset-info datasets/rx200_sample --verify   # also read every file: exit 2 naming what is damaged
"""

from __future__ import annotations

import argparse
import json
import sys

from rx200_learn.data.info import dataset_info, format_info
from rx200_learn.data.integrity import RECOVER, verify
from rx200_learn.errors import RX200Error, fail


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="rx200-dataset-info", description=__doc__)
    ap.add_argument("root", help="the dataset folder")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ap.add_argument("--verify", action="store_true", help="read every file and check each episode's rows and "
                    "video frames (exit 2 naming the damaged file)")
    a = ap.parse_args(argv)
    try:
        d = dataset_info(a.root)
        problems = verify(a.root) if a.verify else []
    except RX200Error as exc:
        return fail("rx200-dataset-info", exc)
    if a.verify:
        d["verified"] = {"ok": not problems, "problems": problems}
    print(json.dumps(d, indent=2) if a.json else format_info(d))
    if problems:
        for p in problems:
            print(f"rx200-dataset-info: damaged: {p}", file=sys.stderr)
        return fail("rx200-dataset-info", f"{a.root} is damaged ({len(problems)} problems above); {RECOVER}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
