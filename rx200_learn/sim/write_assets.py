"""Regenerate rx200_learn/sim/assets/ (rx200.xml, scene.xml, board.png) from the configs:

    python -m rx200_learn.sim.write_assets [--output_dir=DIR]

View the result with ``python -m mujoco.viewer --mjcf=rx200_learn/sim/assets/scene.xml``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rx200_learn.sim.mjcf import ASSETS, asset_files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Write rx200_learn/sim/assets/ from the configs.")
    ap.add_argument("--output_dir", default=str(ASSETS))
    args = ap.parse_args(argv)
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, data in asset_files().items():
        (out / name).write_bytes(data)
        print(f"wrote {out / name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
