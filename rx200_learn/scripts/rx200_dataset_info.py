"""rx200-dataset-info: what a recorded dataset holds (LeRobot info + rx200 episode records).

    rx200-dataset-info --dataset.root=datasets/rx200_sample [--json=true]
    rx200-dataset-info --dataset.root=datasets/rx200_sample --verify=true   # read every file: exit 2 naming damage

The work is done in ``rx200_learn.data.info`` and ``rx200_learn.data.integrity``.
"""

from __future__ import annotations

import json
import sys

from rx200_learn.data.info import DatasetInfoConfig, dataset_info, format_info
from rx200_learn.data.integrity import RECOVER, verify
from rx200_learn.errors import RX200Error, fail, parse_config


def main(argv=None) -> int:
    cfg = parse_config("rx200-dataset-info", DatasetInfoConfig, argv, positional="--dataset.root")
    root = cfg.dataset.root
    if not root:
        return fail("rx200-dataset-info", "--dataset.root: give the dataset folder (--dataset.root=DIR)")
    try:
        d = dataset_info(root)
        problems = verify(root) if cfg.verify else []
    except RX200Error as exc:
        return fail("rx200-dataset-info", exc)
    if cfg.verify:
        d["verified"] = {"ok": not problems, "problems": problems}
    print(json.dumps(d, indent=2) if cfg.json else format_info(d))
    if problems:
        for p in problems:
            print(f"rx200-dataset-info: damaged: {p}", file=sys.stderr)
        return fail("rx200-dataset-info", f"{root} is damaged ({len(problems)} problems above); {RECOVER}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
