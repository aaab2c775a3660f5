"""rx200-train: stock ``lerobot-train`` with offline-safe defaults and presets from configs/train/.

    rx200-train --dataset.repo_id=local/NAME --dataset.root=DIR --policy.type=act --steps=N --batch_size=B \\
        --output_dir=OUT
    rx200-train --preset=diffusion_cpu --dataset.repo_id=local/NAME --dataset.root=DIR --output_dir=OUT
    rx200-train ... --print_command=true                  # show the lerobot-train command and stop
    rx200-train ... --num_processes=4                     # several GPUs: the same run under `accelerate launch`
    rx200-train ... --inputs=state,environment_state      # what the policy sees (default: every observation)
    rx200-train ... --inputs=state,environment_state,tool # + the tool point and each block relative to it
    rx200-train ... --inputs=state,environment_state,tool,near  # + their near-field copy (tanh(offset / 30 mm))
    rx200-train --policy.path=CKPT ... --steps=N --cosine_lr=1e-4  # AdamW, warm-up, cosine decay to 1 % over N
    rx200-train ... --inputs=state,environment_state,tool --env_state=truth  # the simulator's truth (an ablation)

The work is done in ``rx200_learn.training.train``.
"""

from __future__ import annotations

import os
import shlex
import sys
import time
from pathlib import Path

from rx200_learn.errors import RX200Error, fail
from rx200_learn.training.train import build_command, run_trainer, write_summary


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        cmd, flags = build_command(argv)
    except RX200Error as exc:
        return fail("rx200-train", exc)
    print("rx200-train:", shlex.join(cmd), flush=True)
    if flags.get("print_command") == "true":
        return 0
    env = {**os.environ, "HF_HUB_OFFLINE": os.environ.get("HF_HUB_OFFLINE", "1")}
    t0 = time.time()
    rc = run_trainer(cmd, env)
    if rc is None:
        print(f"rx200-train: interrupted; checkpoints saved so far are in {flags['output_dir']}/checkpoints "
              f"(--resume=true goes on)", file=sys.stderr)
        return 130
    wall = time.time() - t0
    if rc != 0:
        print(f"rx200-train: lerobot-train exited with {rc}", file=sys.stderr)
        return rc
    ckpt = Path(flags["output_dir"]) / "checkpoints" / "last" / "pretrained_model"
    if not (ckpt / "config.json").is_file():
        print(f"rx200-train: training ended but {ckpt} has no checkpoint", file=sys.stderr)
        return 1
    write_summary(Path(flags["output_dir"]), flags, wall)
    print(f"rx200-train: checkpoint {ckpt}\n  evaluate: rx200-eval --policy.type=lerobot --policy.path={ckpt} "
          f"--suite=configs/eval/learning.yaml")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
