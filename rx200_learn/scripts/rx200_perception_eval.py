"""rx200-perception-eval: the paper's perception protocols in the simulator, written as JSON, Markdown and images.

    rx200-perception-eval --protocol=grid --seed=0 --output_dir=DIR [--randomize=true] [--repeats=2]
    rx200-perception-eval --protocol=stacks --seed=0 --output_dir=DIR
    rx200-perception-eval --protocol=grid --realism=true   # the camera as imperfect as the real L515

The work is done in ``rx200_learn.eval.perception``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rx200_learn.errors import parse_config
from rx200_learn.eval.perception import PerceptionEvalConfig, run


def main(argv=None) -> int:
    cfg = parse_config("rx200-perception-eval", PerceptionEvalConfig, argv)
    try:
        result = run(cfg)
    except ValueError as exc:
        print(f"rx200-perception-eval: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result["overall"], indent=2))
    print(f"wrote {Path(cfg.output_dir) / 'perception_eval.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
