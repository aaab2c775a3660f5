"""rx200-compare: line policies up on identical seeds from rx200-eval output folders.

    rx200-compare outputs/eval_expert outputs/eval_act [--output_dir=outputs/compare]

For every task/level cell the policies share: success with Wilson 95 % intervals, mean score, mean episode time
(simulated s), the commonest failure reasons, and paired differences against the first folder (seeds one solves
and the other does not, exact McNemar p). Writes compare.json, compare.md and compare.png; prints the table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rx200_learn.eval.compare import CompareError, compare, markdown, plot


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="rx200-compare", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="+", help="rx200-eval output folders (the first is the reference)")
    ap.add_argument("--output_dir", default="outputs/compare")
    a = ap.parse_args(argv)
    try:
        result = compare(a.folders)
    except CompareError as exc:
        print(f"rx200-compare: {exc}", file=sys.stderr)
        return 2
    out = Path(a.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(result)
    (out / "compare.json").write_text(json.dumps(result, indent=2))
    (out / "compare.md").write_text(md + "\n")
    plot(result, out / "compare.png")
    print(md)
    print(f"wrote {out / 'compare.json'}, compare.md and compare.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
