"""rx200-eval: run a policy on seeded task episodes and write lerobot-eval-style results.

    rx200-eval --policy.type=expert --task=pick_and_sort --level=1 --episodes=20 --seed=0 --output_dir=DIR
    rx200-eval --policy.type=expert --policy.oracle=true --task=all --level=all --episodes=30 --workers=2
    rx200-eval --policy.type=lerobot --policy.path=OUT/checkpoints/last/pretrained_model --suite=configs/eval/quick.yaml
    rx200-eval --policy.type=random --task=click_to_grab --episodes=10 --videos=2

The work is done in ``rx200_learn.eval.run``.
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from rx200_learn.errors import RX200Error, check_writable, fail, parse_config
from rx200_learn.eval.run import EvalConfig, merge, run, suite_cells, table, write_results
from rx200_learn.stops import stops_as_ctrl_c


def main(argv=None) -> int:
    cfg = parse_config("rx200-eval", EvalConfig, argv)
    out = Path(cfg.output_dir)
    if cfg.merge:
        try:
            result = merge([f for f in cfg.merge.split(",") if f], cfg)
            out.mkdir(parents=True, exist_ok=True)
            write_results(out, result)
        except RX200Error as exc:
            return fail("rx200-eval", exc)
        print(table(result))
        print(f"wrote {out / 'eval_info.json'} and episodes.jsonl (merged from {len(result['merged_from'])} runs)")
        return 0
    journal = out / "episodes.partial.jsonl"
    created = not out.exists()
    try:
        suite_cells(cfg)
        check_writable("--output_dir", out)
        out.mkdir(parents=True, exist_ok=True)
        journal.unlink(missing_ok=True)
        with stops_as_ctrl_c():
            result = run(cfg, journal)
        write_results(out, result)
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM, SIGHUP: no eval_info.json; the finished episodes stay in the journal
        print(f"rx200-eval: interrupted; the finished episodes are in {journal} (no results written)",
              file=sys.stderr)
        return 130
    except (RX200Error, OSError) as exc:  # a refused run leaves no partial results behind
        with contextlib.suppress(OSError):
            journal.unlink(missing_ok=True)
            if created and not any(out.iterdir()):
                out.rmdir()
        if isinstance(exc, OSError):
            return fail("rx200-eval", f"cannot write to {out}: {exc}")
        return fail("rx200-eval", exc)
    journal.unlink(missing_ok=True)
    print(table(result))
    print(f"wrote {out / 'eval_info.json'} and episodes.jsonl")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
