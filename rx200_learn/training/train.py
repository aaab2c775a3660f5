"""The work of ``rx200-train`` (its command line: ``rx200_learn.scripts.rx200_train``): stock ``lerobot-train`` with
offline-safe defaults and presets from configs/train/.

``build_command(argv)`` takes ``--key=value`` arguments: its own (``OWN``: --preset, --print_command,
--num_processes, --inputs, --cosine_lr, --env_state, --env_state_norm, --action_space, --action_labels) and every
other flag, which goes to lerobot-train unchanged (hence a parser of its own rather than draccus). Precedence: the
command line > the preset > the built-in defaults (no backbone download, no hub push, no trackio, PyAV video
decoding, device auto).
``--inputs`` picks what the policy sees (``--policy.input_features``); without images, training reads a copy of
the dataset without its videos (OUT.lowdim_dataset, rx200_learn.training.views), decodes no frames and holds the
frame table in memory (rx200_learn.training.memory: the same samples, ~10x faster than LeRobot's Arrow reads). ``tool``
appends the tool features (rx200_learn.envs.tool_state) to environment_state in that copy; evaluation computes the
same features live (rx200-eval: automatically from the checkpoint's input size; lerobot-eval: --env.tool_state=true).
``near`` (with ``tool``) appends their near-field group too (lerobot-eval: also --env.near_field=true); on a
perceived-state recording, which holds the tool features already, ``tool,near`` recomputes them with the group.
``grasp`` appends the grasp-pose features last (rx200_learn.envs.grasp_state: the joint angles of a straight-down
grasp at each block slot and goal point; rx200-eval: automatically; lerobot-eval: --env.grasp_state=true).
``--action_labels=move_end`` labels each frame with the joint targets at the end of its move instead of the
recorded trajectory point (rx200_learn.training.labels: the policy predicts waypoints, the servos' profile moves the
arm there; on the same training view). ``--action_space=tool`` trains the policy to predict the tool pose
(rx200_learn.envs.tool_action) on that copy with its actions converted; the checkpoint's postprocessor turns
predictions back into joint targets, so it runs wherever a joint-target checkpoint does; ``--action_space=goal``
likewise with the tool point's xy relative to the goal's pick and place points and a pick phase (its pipelines keep
each observation's goal to decode the prediction with). Without
``--preset``, ``--policy.type=act`` picks ``act_cpu`` or ``act_gpu`` by whether CUDA is available (likewise
diffusion). The result is a normal LeRobot checkpoint: OUT/checkpoints/last/pretrained_model, which
``rx200-eval --policy.type=lerobot --policy.path=...`` and stock ``lerobot-eval --policy.path=...`` take.
"""

from __future__ import annotations

import sys
from pathlib import Path

import yaml

from rx200_learn.data.integrity import read_info
from rx200_learn.errors import ConfigError, check_writable
from rx200_learn.policies.lerobot_policy import checkpoint_config
from rx200_learn.stops import run_child

PRESETS = Path(__file__).resolve().parents[2] / "configs" / "train"
DEFAULTS = {
    "policy.pretrained_backbone_weights": "null",  # the ImageNet weights would be downloaded
    "policy.push_to_hub": "false",
    "trackio.enable": "false",
    "dataset.video_backend": "pyav",  # torchcodec needs system FFmpeg libraries
}
OWN = ("preset", "print_command", "num_processes", "inputs", "cosine_lr", "env_state", "env_state_norm",
       "action_space", "action_labels")
ENV_STATE_NORMS = ("identity", "mean_std")  # --env_state_norm: LeRobot's default for ENV features, or mean/std
COSINE_WARMUP_STEPS = 300  # --cosine_lr: linear warm-up (at most a tenth of the run), then cosine decay
COSINE_FLOOR = 0.01  # --cosine_lr: the learning rate decays to this fraction of the peak by the last step
INPUT_GROUPS = {"state": "observation.state", "environment_state": "observation.environment_state",
                "images": "observation.images.", "depth": "observation.images.overhead_depth"}
TOOL_GROUP = "tool"  # not a recorded feature: appended to environment_state by the training view
NEAR_GROUP = "near"  # the tool features' near-field group (rx200_learn.envs.tool_state), after them
GRASP_GROUP = "grasp"  # the grasp-pose features (rx200_learn.envs.grasp_state), appended last by the training view
# integer flags checked here (lerobot-train would fail on them after loading the dataset): the least value allowed
INT_FLAGS = {"steps": 1, "batch_size": 1, "num_processes": 1, "save_freq": 1, "log_freq": 1, "eval_freq": 0,
             "num_workers": 0, "seed": 0}


def _parse(argv: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for a in argv:
        if not a.startswith("--") or "=" not in a:
            raise ConfigError(f"arguments look like --key=value, got {a!r}")
        k, v = a[2:].split("=", 1)
        out[k] = v
    return out


def _value(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def load_preset(name: str) -> dict[str, str]:
    """A preset by name (configs/train/NAME.yaml) or path: a flat mapping of lerobot-train flags."""
    path = Path(name) if name.endswith((".yaml", ".yml")) else PRESETS / f"{name}.yaml"
    if not path.is_file():
        names = sorted(p.stem for p in PRESETS.glob("*.yaml"))
        raise ConfigError(f"--preset={name}: no such preset; expected one of {names} or a .yaml path")
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a preset is a mapping of lerobot-train flags (policy.type: act, ...)")
    return {str(k): _value(v) for k, v in data.items()}


def _cuda() -> bool:
    try:
        import torch

        return bool(torch.cuda.is_available())
    except ImportError:
        return False


def _groups(inputs: str) -> list[str]:
    """The comma-separated names of ``--inputs``."""
    return [n.strip() for n in inputs.split(",") if n.strip()]


def input_features(root: str | Path, inputs: str, truth: bool = False) -> str:
    """--policy.input_features as JSON for the comma-separated groups (state, environment_state, images, depth)
    or feature keys in ``inputs``, with the shapes LeRobot derives from the dataset at ``root`` (``truth``: its
    truth.environment_state as environment_state)."""
    import json

    from lerobot.configs.types import FeatureType
    from lerobot.utils.feature_utils import dataset_to_policy_features

    info = read_info(root)
    if truth:
        from rx200_learn.training.views import with_truth

        info = with_truth(info, root)
    names = _groups(inputs)
    near = NEAR_GROUP in names
    if near:
        if TOOL_GROUP not in names:
            raise ConfigError("--inputs: 'near' is the near-field copy of the tool features; add 'tool' "
                              "(e.g. --inputs=state,environment_state,tool,near)")
        names.remove(NEAR_GROUP)
    if GRASP_GROUP in names:  # sized from the recorded layout, before the tool features widen it
        info = _with_appended_group(root, info, names, GRASP_GROUP)
        names.remove(GRASP_GROUP)
    if TOOL_GROUP in names:
        info = _with_appended_group(root, info, names, TOOL_GROUP, near)
        names.remove(TOOL_GROUP)
    features = {k: f for k, f in dataset_to_policy_features(info["features"]).items()
                if f.type is not FeatureType.ACTION}
    chosen: dict[str, object] = {}
    for name in names:
        prefix = INPUT_GROUPS.get(name, name)
        hits = [k for k in features if k == prefix or (prefix.endswith(".") and k.startswith(prefix))]
        if not hits:
            raise ConfigError(f"--inputs: {name!r} matches no observation of {root} (it has {sorted(features)}); "
                              f"use {sorted(INPUT_GROUPS)} or feature keys")
        chosen.update({k: features[k] for k in hits})
    if not chosen:
        raise ConfigError("--inputs is empty; name at least one of state, environment_state, images")
    return json.dumps({k: {"type": f.type.name, "shape": list(f.shape)} for k, f in chosen.items()})


def _with_appended_group(root: str | Path, info: dict, names: list[str], group: str,
                         near_field: bool = False) -> dict:
    """``info`` with environment_state as long as the training view makes it with ``group`` appended: ``tool``
    (the tool features, and their near-field group when ``near_field``) or ``grasp`` (the grasp poses)."""
    from rx200_learn.envs.grasp_state import grasp_state_size
    from rx200_learn.envs.tool_state import tool_state_size
    from rx200_learn.schema import ENV_STATE_KEY
    from rx200_learn.training.views import dataset_goal_size, dataset_max_blocks, recorded_tool_columns

    if not {"environment_state", ENV_STATE_KEY} & set(names):
        raise ConfigError(f"--inputs: '{group}' is appended to environment_state; add environment_state "
                          f"(e.g. --inputs=state,environment_state,{group})")
    if any(n in ("images", "depth") or n.startswith("observation.images.") for n in names):
        raise ConfigError(f"--inputs: '{group}' is available for policies without images (the training view that "
                          f"adds it drops the videos)")
    feature = info["features"].get(ENV_STATE_KEY)
    if feature is None or dataset_max_blocks(info) == 0:
        raise ConfigError(f"--inputs: '{group}' needs {ENV_STATE_KEY} with block slots, which {root} lacks")
    blocks, goal = dataset_max_blocks(info), dataset_goal_size(info)
    if goal % 2:
        raise ConfigError(f"--inputs: '{group}' reads the goal part of {ENV_STATE_KEY} as xy points; {root} has "
                          f"{goal} goal values")
    extra = (tool_state_size(blocks, goal, near_field) - recorded_tool_columns(info) if group == TOOL_GROUP
             else grasp_state_size(blocks, goal))  # a perceived recording's tool features are recomputed in place
    wide = {**feature, "shape": [feature["shape"][0] + extra]}
    return {**info, "features": {**info["features"], ENV_STATE_KEY: wide}}


def _holds_truth(root: str | Path) -> bool:
    """Whether a dataset's environment_state is the simulator's truth already (recorded with --env_state=truth)."""
    import json

    from rx200_learn.envs.state_layout import env_state_of_names
    from rx200_learn.schema import ENV_STATE_KEY, TRUTH_KEY

    feats = json.loads((Path(root) / "meta" / "info.json").read_text())["features"]
    return ENV_STATE_KEY in feats and TRUTH_KEY not in feats and env_state_of_names(
        feats[ENV_STATE_KEY].get("names")) == "truth"


def env_state_normalization(policy_type: str) -> str:
    """--policy.normalization_mapping as JSON: the policy type's own mapping plus mean/std for ENV features
    (observation.environment_state; LeRobot leaves them unnormalised by default). The training view floors their
    std (rx200_learn.training.views.ENV_STD_FLOOR)."""
    import dataclasses
    import json

    import lerobot.policies  # noqa: F401  (registers the policy types)
    from lerobot.configs.policies import PreTrainedConfig

    try:
        cls = PreTrainedConfig.get_choice_class(policy_type)
    except KeyError as exc:
        raise ConfigError(f"--policy.type={policy_type!r} is not a LeRobot policy type") from exc
    field = {f.name: f for f in dataclasses.fields(cls)}["normalization_mapping"]  # no instance: no device probe
    default = field.default_factory() if field.default_factory is not dataclasses.MISSING else field.default
    mapping = {str(k): getattr(v, "value", str(v)) for k, v in default.items()}
    return json.dumps({**mapping, "ENV": "MEAN_STD"})


def cosine_flags(peak_lr: str, steps: str | None) -> dict[str, str]:
    """lerobot-train flags for ``--cosine_lr=PEAK``: AdamW (ACT's weight decay 1e-4) instead of the policy's preset
    optimiser (constant lr for ACT), a linear warm-up, then cosine decay to COSINE_FLOOR x PEAK at the last step."""
    try:
        peak, n = float(peak_lr), int(steps) if steps is not None else 0
    except ValueError:
        raise ConfigError(f"--cosine_lr={peak_lr!r} needs a number and --steps=N an integer") from None
    if not peak > 0 or n < 1:
        raise ConfigError(f"--cosine_lr={peak_lr} needs a learning rate > 0 and --steps=N (the decay ends at step N)")
    return {"use_policy_training_preset": "false", "optimizer.type": "adamw", "optimizer.lr": str(peak),
            "optimizer.weight_decay": "1e-4", "scheduler.type": "cosine_decay_with_warmup",
            "scheduler.num_warmup_steps": str(min(COSINE_WARMUP_STEPS, n // 10)), "scheduler.num_decay_steps": str(n),
            "scheduler.peak_lr": str(peak), "scheduler.decay_lr": f"{peak * COSINE_FLOOR:g}"}


def build_command(argv: list[str]) -> tuple[list[str], dict[str, str]]:
    """(the command to run, the merged flags); ConfigError for anything that would fail later."""
    cli = _parse(argv)
    if cli.get("resume") == "true" and "config_path" in cli:
        return _resume_command(cli)
    own = {k: cli.pop(k) for k in OWN if k in cli}
    preset = own.get("preset")
    if preset is None and "policy.type" in cli:
        auto = f"{cli['policy.type']}_{'gpu' if _cuda() else 'cpu'}"
        preset = auto if (PRESETS / f"{auto}.yaml").is_file() else None
    flags = {**DEFAULTS, **(load_preset(preset) if preset else {}), **cli}
    if "cosine_lr" in own:
        flags.update(cosine_flags(own["cosine_lr"], flags.get("steps")))
    if "policy.type" not in flags and "policy.path" not in flags and "config_path" not in flags:
        raise ConfigError("say which policy to train: --policy.type=act|diffusion|... or --preset=NAME")
    if flags.get("policy.device", "auto") == "auto":
        flags["policy.device"] = "cuda" if _cuda() else "cpu"
    _check_ints({**flags, **own})
    root = flags.get("dataset.root")
    if not root or not (Path(root) / "meta" / "info.json").is_file():
        raise ConfigError(f"--dataset.root={root!r} is not a LeRobot dataset (no meta/info.json); record one with "
                          f"rx200-record")
    read_info(root)
    if "policy.path" in flags:
        checkpoint_config(flags["policy.path"])
    flags.setdefault("dataset.repo_id", f"local/{Path(root).name}")
    out = flags.get("output_dir")
    if not out:
        raise ConfigError("--output_dir=OUT is required (the checkpoint goes to OUT/checkpoints/last/pretrained_model)")
    check_writable("--output_dir", out)
    if Path(out).exists() and flags.get("resume", "false") != "true":
        raise ConfigError(f"--output_dir={out} exists; pick a new folder or pass --resume=true "
                          f"--config_path={out}/checkpoints/last/pretrained_model/train_config.json")
    preset_inputs = flags.pop("inputs", None)  # a preset may choose the inputs too; the command line wins
    inputs = own.get("inputs", preset_inputs)
    trainer = "lerobot.scripts.lerobot_train"
    env_state = own.get("env_state", "perceived")
    if env_state not in ("perceived", "truth"):
        raise ConfigError(f"--env_state must be perceived (the dataset's environment_state, as recorded) or truth "
                          f"(the simulator's truth it keeps under truth.environment_state: an ablation), got "
                          f"{env_state!r}")
    truth = env_state == "truth" and not _holds_truth(root)  # a truth-state recording needs no swap
    if truth and not inputs:
        raise ConfigError("--env_state=truth trains on a view of the dataset: name the inputs, e.g. "
                          "--inputs=state,environment_state,tool")
    norm = own.get("env_state_norm", "identity")
    if norm not in ENV_STATE_NORMS:
        raise ConfigError(f"--env_state_norm must be one of {list(ENV_STATE_NORMS)}, got {norm!r}")
    action_space = _action_space(own.get("action_space"), flags.get("policy.path"), inputs)
    move_end = _move_end_labels(own.get("action_labels"), inputs)
    if norm == "mean_std" and ("policy.path" in flags or "policy.type" not in flags or not inputs):
        raise ConfigError("--env_state_norm=mean_std is for a new policy trained on the low-dimensional view "
                          "(--policy.type or --preset, with --inputs); a checkpoint (--policy.path) keeps the "
                          "normalisation it was trained with")
    if inputs:
        flags["policy.input_features"] = input_features(root, inputs, truth)
        if truth and "observation.images." in flags["policy.input_features"]:
            raise ConfigError("--env_state=truth is for policies without images (its training view drops the videos)")
        if action_space != "joint" and "observation.images." in flags["policy.input_features"]:
            raise ConfigError(f"--action_space={action_space} is for policies without images (its actions are "
                              f"converted in the training view, which drops the videos)")
        if move_end and "observation.images." in flags["policy.input_features"]:
            raise ConfigError("--action_labels=move_end is for policies without images (its labels are rewritten in "
                              "the training view, which drops the videos)")
        if norm == "mean_std" and "observation.images." in flags["policy.input_features"]:
            raise ConfigError("--env_state_norm=mean_std is for policies without images: their training view floors "
                              "environment_state's std (a policy with images reads the dataset's own statistics)")
        if "observation.images." not in flags["policy.input_features"]:
            trainer = "rx200_learn.training.memory"  # lerobot-train, the frame table in memory (~10x faster reads)
            # batches come from tensors in this process: loader workers would only add their start-up (80 s for a
            # fine-tune's first batch with lerobot-train's default of 4 here) and inter-process copies
            flags.setdefault("num_workers", "0")
            if own.get("print_command") != "true":
                from rx200_learn.training.views import lowdim_view

                view = Path(f"{out.rstrip('/')}.lowdim_dataset")  # no video decoding for a policy that sees none
                groups = _groups(inputs)
                flags["dataset.root"] = str(lowdim_view(root, view, tool_state=TOOL_GROUP in groups,
                                                        near_field=NEAR_GROUP in groups, truth=truth,
                                                        tool_action=action_space == "tool",
                                                        grasp_state=GRASP_GROUP in groups, move_end=move_end,
                                                        goal_action=action_space == "goal"))
                print(f"rx200-train: training on {view} (a copy of {root} without videos, its frames in memory)",
                      flush=True)
    if norm == "mean_std":
        flags["policy.normalization_mapping"] = env_state_normalization(flags["policy.type"])
    args = [f"--{k}={v}" for k, v in flags.items()]
    n = int(own.get("num_processes", "1"))
    if n > 1:
        cmd = [sys.executable, "-m", "accelerate.commands.launch", "--multi_gpu", f"--num_processes={n}",
               "-m", trainer, *args]
    else:
        cmd = [sys.executable, "-m", trainer, *args]
    if own.get("print_command", "false") == "true":
        flags["print_command"] = "true"
    return cmd, flags


def _action_space(asked: str | None, checkpoint: str | None, inputs: str | None) -> str:
    """``--action_space``: joint (the recorded joint targets, the default), tool (the tool pose they command) or goal
    (that pose relative to the goal's pick and place points); a fine-tune (``--policy.path``) keeps its checkpoint's,
    and asking for another is refused."""
    from rx200_learn.envs.tool_action import ACTION_SPACES, checkpoint_action_space

    if asked is not None and asked not in ACTION_SPACES:
        raise ConfigError(f"--action_space must be one of {list(ACTION_SPACES)}, got {asked!r}")
    if checkpoint is not None:
        own = checkpoint_action_space(checkpoint)
        if asked is not None and asked != own:
            raise ConfigError(f"--action_space={asked}: --policy.path={checkpoint} predicts {own}-space actions; "
                              f"a fine-tune keeps them (drop --action_space or pass --action_space={own})")
        asked = own
    space = asked or "joint"
    if space != "joint" and not inputs:
        raise ConfigError(f"--action_space={space} trains on a view of the dataset: name the inputs, e.g. "
                          f"--inputs=state,environment_state")
    return space


def _move_end_labels(asked: str | None, inputs: str | None) -> bool:
    """``--action_labels``: recorded (the default) or move_end (rx200_learn.training.labels); whether to relabel."""
    from rx200_learn.training.labels import ACTION_LABELS

    if asked is not None and asked not in ACTION_LABELS:
        raise ConfigError(f"--action_labels must be one of {list(ACTION_LABELS)}, got {asked!r}")
    if asked == "move_end" and not inputs:
        raise ConfigError("--action_labels=move_end trains on a view of the dataset: name the inputs, e.g. "
                          "--inputs=state,environment_state")
    return asked == "move_end"


def _resume_command(cli: dict[str, str]) -> tuple[list[str], dict[str, str]]:
    """``--resume=true --config_path=OUT/checkpoints/last/pretrained_model/train_config.json``: lerobot-train goes on
    from the run's last checkpoint with the run's own configuration (its dataset, its training view, its output
    folder); other flags would change the run midway, so they are refused."""
    import json

    extra = sorted(set(cli) - {"resume", "config_path", "print_command"})
    if extra:
        raise ConfigError(f"--resume=true --config_path=... goes on with the saved run's own settings; drop "
                          f"{', '.join('--' + k for k in extra)}")
    path = Path(cli["config_path"])
    try:
        saved = json.loads(path.read_text())
        root, out = saved["dataset"]["root"], saved["output_dir"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"--config_path={path}: not a lerobot-train checkpoint's train_config.json ({exc}); it is "
                          f"OUT/checkpoints/last/pretrained_model/train_config.json of the run to go on with") from None
    if not root or not (Path(root) / "meta" / "info.json").is_file():
        raise ConfigError(f"--config_path={path}: the run's dataset {root!r} is gone (no meta/info.json); record it "
                          f"again or start a new run")
    if not (Path(out) / "checkpoints" / "last").exists():
        raise ConfigError(f"--config_path={path}: the run's output folder {out!r} has no checkpoints/last to go on "
                          f"from")
    # a training view (no videos, its frames in memory) trains with the in-memory frame table as it did at the start
    trainer = "rx200_learn.training.memory" if str(root).endswith(".lowdim_dataset") else \
        "lerobot.scripts.lerobot_train"
    flags = {"dataset.root": str(root), "output_dir": str(out), "resume": "true", "config_path": str(path)}
    if cli.get("print_command") == "true":
        flags["print_command"] = "true"
    return [sys.executable, "-m", trainer, f"--config_path={path}", "--resume=true"], flags


def _check_ints(flags: dict[str, str]) -> None:
    for name, least in INT_FLAGS.items():
        if name not in flags:
            continue
        try:
            value = int(flags[name])
        except ValueError:
            raise ConfigError(f"--{name}={flags[name]}: expected an integer") from None
        if value < least:
            raise ConfigError(f"--{name}={value}: must be >= {least}")


def run_trainer(cmd: list[str], env: dict) -> int | None:
    """Run the trainer; its exit code, or None when Ctrl-C, SIGTERM or SIGHUP stopped it (``stops.run_child``)."""
    return run_child(cmd, "rx200-train", env)


def write_summary(out: Path, flags: dict[str, str], wall_s: float) -> None:
    """OUT/rx200_train.json: the flags lerobot-train ran with, the dataset's size and the wall time (s)."""
    import json

    info = json.loads((Path(flags["dataset.root"]) / "meta" / "info.json").read_text())
    (out / "rx200_train.json").write_text(json.dumps({
        "flags": flags, "wall_s": round(wall_s, 1), "dataset_episodes": info.get("total_episodes"),
        "dataset_frames": info.get("total_frames"), "fps": info.get("fps")}, indent=2))
