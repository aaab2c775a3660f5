"""rx200-dagger: DAgger with the scripted expert as the oracle, round over round on the same evaluation seeds.

    rx200-dagger --policy.path=CKPT/pretrained_model --dataset.root=EXPERT_DATA --task=click_to_grab --level=1 \\
        --rounds=2 --episodes=40 --train_steps=1000 --output_dir=outputs/dagger

The work is done in ``rx200_learn.training.dagger``.
"""

from __future__ import annotations

import sys

from rx200_learn.errors import RX200Error, fail, parse_config
from rx200_learn.stops import stops_as_ctrl_c
from rx200_learn.training.dagger import DaggerConfig, run


def main(argv=None) -> int:
    cfg = parse_config("rx200-dagger", DaggerConfig, argv)
    try:
        with stops_as_ctrl_c():
            run(cfg)
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM, SIGHUP: the running step is stopped, finished rounds stay
        print(f"rx200-dagger: interrupted; finished rounds are kept in {cfg.output_dir}/dagger.json, run again to go "
              f"on", file=sys.stderr)
        return 130
    except RX200Error as exc:
        return fail("rx200-dagger", exc)
    except RuntimeError as exc:
        print(f"rx200-dagger: {exc}; finished rounds are kept in {cfg.output_dir}/dagger.json, run again to go on",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
