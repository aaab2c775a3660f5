"""rx200-compare: line policies up on identical seeds from rx200-eval output folders.

    rx200-compare --folders=outputs/eval_expert,outputs/eval_act [--output_dir=outputs/compare]

For every task/level cell the policies share: success with Wilson 95 % intervals, mean score, mean episode time
(simulated s), the commonest failure reasons, and paired differences against the first folder (seeds one solves
and the other does not, exact McNemar p). Writes compare.json, compare.md and compare.png; prints the table.
The work is done in ``rx200_learn.eval.compare``.
"""

from __future__ import annotations

from pathlib import Path

from rx200_learn.errors import RX200Error, check_writable, fail, parse_config
from rx200_learn.eval.compare import CompareConfig, compare, write_report


def main(argv=None) -> int:
    cfg = parse_config("rx200-compare", CompareConfig, argv, positional="--folders")
    out = Path(cfg.output_dir)
    try:
        result = compare(cfg.folder_list())
        check_writable("--output_dir", out)
        md = write_report(result, out)
    except RX200Error as exc:
        return fail("rx200-compare", exc)
    except OSError as exc:
        return fail("rx200-compare", f"cannot write to {out}: {exc}")
    print(md)
    print(f"wrote {out / 'compare.json'}, compare.md and compare.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
