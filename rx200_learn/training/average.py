"""Uniform weight averaging of LeRobot checkpoints fine-tuned from one parent ("model soup", Wortsman et al. 2022).

Runs that start from the same checkpoint and differ only in their training seed (sample order, dropout) land in
one basin; the mean of their weights is one policy that is often better than each run, at no training cost:

    python -m rx200_learn.training.average --checkpoints=A/pretrained_model,B/pretrained_model \\
        --output_dir=soup/pretrained_model

The output is an ordinary ``pretrained_model`` folder (the first checkpoint's config and processor files, the
averaged ``model.safetensors``), so ``rx200-eval --policy.path`` and stock ``lerobot-eval`` run it. Refused (exit 2,
nothing written) unless every checkpoint has the same policy config, the same tensors (names, shapes, dtypes) and
the same normalisation statistics (of the features it normalises): averaging is only meaningful for runs of one
recipe on one dataset.
"""

from __future__ import annotations

import json
import shutil
import sys
import uuid
from dataclasses import dataclass
from pathlib import Path

from rx200_learn.errors import ConfigError, fail, parse_config

PROG = "python -m rx200_learn.training.average"
WEIGHTS = "model.safetensors"
# config.json keys that may differ between runs of one recipe (where the run put its outputs, the device)
_RUN_KEYS = {"pretrained_path", "device", "push_to_hub", "repo_id"}


def _config(path: Path) -> dict:
    cfg = json.loads((path / "config.json").read_text())
    return {k: v for k, v in cfg.items() if k not in _RUN_KEYS}


def _normalisation_stats(path: Path, cfg: dict) -> dict:
    """The statistics the policy's (un)normalisers use: those of features whose type the config normalises (an
    ENV feature is IDENTITY in LeRobot's ACT: its statistics are carried but never applied)."""
    from safetensors.torch import load_file

    mapping = cfg.get("normalization_mapping", {})
    features = {**cfg.get("input_features", {}), **cfg.get("output_features", {})}
    used = tuple(f"{name}." for name, ft in features.items() if mapping.get(ft["type"], "IDENTITY") != "IDENTITY")
    return {f.name: {k: v for k, v in load_file(f).items() if k.startswith(used)}
            for f in sorted(path.glob("policy_*processor*.safetensors"))}


def average_checkpoints(checkpoints: list[str | Path], output_dir: str | Path) -> Path:
    """Write the uniform average of ``checkpoints`` (LeRobot pretrained_model folders) to ``output_dir``."""
    import torch
    from safetensors.torch import load_file, save_file

    paths = [Path(c) for c in checkpoints]
    if len(paths) < 2:
        raise ConfigError(f"--checkpoints: give at least two checkpoints to average, got {len(paths)}")
    for p in paths:
        if not (p / "config.json").is_file() or not (p / WEIGHTS).is_file():
            raise ConfigError(f"--checkpoints: {p} is not a LeRobot pretrained_model folder (config.json, {WEIGHTS})")
    out = Path(output_dir)
    if out.exists():
        raise ConfigError(f"--output_dir={out} exists; pick a new folder")
    first_cfg = _config(paths[0])
    first_proc = _normalisation_stats(paths[0], first_cfg)
    total, first = None, None
    for p in paths:
        if _config(p) != first_cfg:
            raise ConfigError(f"--checkpoints: {p}'s policy config differs from {paths[0]}'s: not one recipe")
        proc = first_proc if p == paths[0] else _normalisation_stats(p, first_cfg)
        if proc.keys() != first_proc.keys() or any(
                proc[f].keys() != first_proc[f].keys() or any(not torch.equal(proc[f][k], first_proc[f][k])
                                                             for k in proc[f]) for f in proc):
            raise ConfigError(f"--checkpoints: {p}'s normalisation statistics differ from {paths[0]}'s: "
                              "not trained on one dataset")
        weights = load_file(p / WEIGHTS)
        if first is None:
            first = weights
            total = {k: v.double() for k, v in weights.items() if v.is_floating_point()}
            continue
        if weights.keys() != first.keys() or any(weights[k].shape != first[k].shape for k in weights):
            raise ConfigError(f"--checkpoints: {p}'s tensors differ from {paths[0]}'s in names or shapes")
        if any(weights[k].dtype != first[k].dtype for k in weights):
            raise ConfigError(f"--checkpoints: {p}'s tensors differ from {paths[0]}'s in dtype")
        for k, v in weights.items():
            if v.is_floating_point():
                total[k] += v.double()
            elif not torch.equal(v, first[k]):  # integer buffers (counters): equal in runs of one recipe
                raise ConfigError(f"--checkpoints: the integer tensor {k!r} differs between checkpoints")
    mean = {k: (total[k] / len(paths)).to(v.dtype).contiguous() if v.is_floating_point() else v
            for k, v in first.items()}
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        for f in paths[0].iterdir():
            if f.is_file() and f.name != WEIGHTS:
                shutil.copy2(f, tmp / f.name)
        save_file(mean, tmp / WEIGHTS, metadata={"rx200_average_of": json.dumps([str(p) for p in paths])})
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


@dataclass
class AverageConfig:
    """Uniform weight average of LeRobot checkpoints of one recipe -> one pretrained_model folder."""

    checkpoints: str = ""  # comma-separated pretrained_model folders (at least two)
    output_dir: str = ""  # the new pretrained_model folder (must not exist)


def main(argv: list[str] | None = None) -> int:
    args = parse_config(PROG, AverageConfig, argv)
    if not args.output_dir:
        return fail(PROG, "--output_dir is required (the new pretrained_model folder)")
    try:
        out = average_checkpoints([c for c in args.checkpoints.split(",") if c], args.output_dir)
    except ConfigError as exc:
        return fail(PROG, str(exc))
    print(f"{PROG}: wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
