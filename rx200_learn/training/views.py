"""Views of a recorded dataset for training. ``lowdim_view(src, dst)``: the same LeRobot v3 dataset without its
video features (data parquet and tasks shared as hard links where the filesystem allows, metadata rewritten), so
a policy that sees only ``observation.state`` / ``observation.environment_state`` trains without decoding a video
frame per sample (on this CPU decoding cost more than the update of a low-dimensional ACT).
``lowdim_view(src, dst, tool_state=True)`` also appends the tool features (``rx200_learn.envs.tool_state``: the tool
point, and each block and goal point relative to it) to ``observation.environment_state``, computed from each frame's
``observation.state``, with its stats recomputed (per episode and overall) the way LeRobot computes them (a
perceived-state recording ends with them already: they are recomputed in place, identical);
``near_field=True`` appends the near-field group as well (training input group ``near``); ``grasp_state=True``
appends the grasp-pose features last (``rx200_learn.envs.grasp_state``, training input group ``grasp``: the joint
angles of a straight-down grasp at each block slot and goal point).
``lowdim_view(src, dst, truth=True)`` (rx200-train ``--env_state=truth``, an ablation) puts the simulator's truth that a
perceived-state recording keeps under ``truth.environment_state`` in place of ``observation.environment_state`` (the
tool features, if asked for, are then computed from the truth).
``lowdim_view(src, dst, tool_action=True)`` (rx200-train ``--action_space=tool``) turns each frame's ``action`` (joint
targets) into the tool pose it commands (``rx200_learn.envs.tool_action``), its names and stats with it.
``lowdim_view(src, dst, goal_action=True)`` (``--action_space=goal``) turns it into the goal-relative tool action
(the tool point's xy less the pick and the place point of the frame's goal, and the pick phase:
``rx200_learn.envs.tool_action``), episode by episode, and puts the goal's cubes first in environment_state
(``rx200_learn.envs.goal_cubes``: the cube at the pick point and the top of the stack at the place point, no other).
``lowdim_view(src, dst, move_end=True)`` (rx200-train ``--action_labels=move_end``) labels each frame with the joint
targets at the end of its move (``rx200_learn.training.labels``), before any tool-space conversion.
Every view's ``observation.environment_state`` std in meta/stats.json is floored at ENV_STD_FLOOR, so that a policy
normalising it (rx200-train ``--env_state_norm=mean_std``) scales the mm features, only centres those already within
+-1 (yaw, flags, tanh features) and passes a feature constant in the data (an empty slot) through unscaled instead of
dividing by ~0; a policy that does not normalise it (LeRobot's default) is unaffected."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from rx200_learn.data.store import is_dataset
from rx200_learn.envs.tool_state import BLOCK_STRIDE, check_near_field, tool_state_names
from rx200_learn.envs.tool_state import tool_state as tool_features
from rx200_learn.errors import ConfigError
from rx200_learn.schema import ACTION, ACTION_NAMES, ENV_STATE_KEY, STATE_KEY, TRUTH_KEY

VIEW_NOTE = "meta/rx200_view.json"
ENV_STD_FLOOR = 1.0  # positions and offsets (mm) are scaled by their std; yaw (rad), 0/1 flags and tanh features
# (all within +-1 already) and constant features are only centred


def _link_or_copy(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def _fingerprint(src: Path, tool_state: bool, near_field: bool = False, truth: bool = False,
                 tool_action: bool = False, grasp_state: bool = False, move_end: bool = False,
                 goal_action: bool = False) -> dict:
    info = src / "meta" / "info.json"
    note = {"source": str(src.resolve()), "info_mtime_ns": info.stat().st_mtime_ns, "info_size": info.stat().st_size,
            "env_std_floor": ENV_STD_FLOOR}
    if truth:
        note["truth"] = True
    if tool_state:
        note["tool_state"] = True
    if near_field:
        note["near_field"] = True
    if tool_action:
        note["tool_action"] = True
    if grasp_state:
        note["grasp_state"] = True
    if move_end:
        note["move_end"] = True
    if goal_action:
        note["goal_action"] = True
        note["goal_cubes_first"] = True
    return note


def _view_note(root: str | Path) -> dict:
    """What a training view was written with (its VIEW_NOTE; {} for a folder that is not a view)."""
    note = Path(root) / VIEW_NOTE
    try:
        kept = json.loads(note.read_text()) if note.is_file() else {}
    except (OSError, ValueError):
        kept = {}
    return kept if isinstance(kept, dict) else {}


def view_action_space(root: str | Path) -> str:
    """``tool`` or ``goal`` for a training view whose ``action`` holds tool-space or goal-relative actions
    (``tool_action`` / ``goal_action``), else ``joint``."""
    kept = _view_note(root)
    return "goal" if kept.get("goal_action") else "tool" if kept.get("tool_action") else "joint"


def view_goal_start(root: str | Path) -> int:
    """Where the goal vector starts in a training view's environment_state (after its block slots)."""
    info = json.loads((Path(root) / "meta" / "info.json").read_text())
    return BLOCK_STRIDE * dataset_max_blocks(info)


def view_goal_cubes_layout(root: str | Path):
    """The ``GoalCubesLayout`` of a goal-relative training view whose environment_state has the goal's cubes first
    (``rx200_learn.envs.goal_cubes``), else None."""
    from rx200_learn.envs.goal_cubes import GoalCubesLayout

    if not _view_note(root).get("goal_cubes_first"):
        return None
    info = json.loads((Path(root) / "meta" / "info.json").read_text())
    return GoalCubesLayout.from_names(info["features"][ENV_STATE_KEY].get("names"))


def dataset_max_blocks(info: dict) -> int:
    """Block slots in a recorded dataset's environment_state (its ``block{i}.present`` names)."""
    names = info["features"].get(ENV_STATE_KEY, {}).get("names") or []
    return sum(1 for n in names if str(n).endswith(".present"))


def dataset_goal_size(info: dict) -> int:
    """Length of the goal vector in a recorded dataset's environment_state (its ``goal{j}`` names; a dataset without
    them, which has the truth layout: what follows the block slots)."""
    names = [str(n) for n in info["features"][ENV_STATE_KEY].get("names") or []]
    goal = sum(1 for n in names if n.startswith("goal") and not n.startswith("goal_point"))
    if goal:
        return goal
    return info["features"][ENV_STATE_KEY]["shape"][0] - BLOCK_STRIDE * dataset_max_blocks(info)


def recorded_tool_columns(info: dict) -> int:
    """How many of environment_state's trailing values are tool features the recording holds already (the
    perceived layout's, from ``tool.x`` on; 0 for the truth layout)."""
    names = [str(n) for n in info["features"].get(ENV_STATE_KEY, {}).get("names") or []]
    return len(names) - names.index("tool.x") if "tool.x" in names else 0


def _check_tool_source(src: Path, info: dict) -> int:
    """The dataset's block slots, checked for the tool features (appended, or recomputed where it holds them)."""
    feature = info["features"].get(ENV_STATE_KEY)
    if feature is None:
        raise ConfigError(f"{src}: the tool features need {ENV_STATE_KEY} (block poses), which this dataset lacks "
                          f"(a real-arm recording); train without 'tool' in --inputs")
    names = [str(n) for n in feature.get("names") or []]
    if any(n.startswith("near.") for n in names):
        raise ConfigError(f"{src}: {ENV_STATE_KEY} already holds the tool features' near-field group")
    max_blocks = dataset_max_blocks(info)
    if max_blocks == 0:
        raise ConfigError(f"{src}: {ENV_STATE_KEY} names no block slots (block{{i}}.present); cannot place the tool "
                          f"features")
    if dataset_goal_size(info) % 2:
        raise ConfigError(f"{src}: the goal part of {ENV_STATE_KEY} has an odd length; the tool features read it "
                          f"as xy points")
    return max_blocks


def _check_grasp_source(src: Path, info: dict) -> int:
    feature = info["features"].get(ENV_STATE_KEY)
    if feature is None:
        raise ConfigError(f"{src}: the grasp-pose features need {ENV_STATE_KEY} (block poses), which this dataset "
                          f"lacks (a real-arm recording); train without 'grasp' in --inputs")
    if any(str(n).startswith("grasp.") for n in feature.get("names") or []):
        raise ConfigError(f"{src}: {ENV_STATE_KEY} already holds the grasp-pose features")
    max_blocks = dataset_max_blocks(info)
    if max_blocks == 0 or dataset_goal_size(info) % 2:
        raise ConfigError(f"{src}: {ENV_STATE_KEY} needs block slots (block{{i}}.present) and a goal vector of xy "
                          f"points for the grasp-pose features")
    return max_blocks


def _check_goal_action_source(src: Path, info: dict) -> int:
    """Where the goal starts in the dataset's environment_state, checked for a pick and a place point."""
    if ENV_STATE_KEY not in info["features"] or dataset_max_blocks(info) == 0:
        raise ConfigError(f"{src}: goal-relative actions read the goal points of {ENV_STATE_KEY} (after its block "
                          f"slots), which this dataset lacks")
    if dataset_goal_size(info) < 4:
        raise ConfigError(f"{src}: goal-relative actions need a goal that starts with a pick and a place point "
                          f"(click_to_grab's [pick x, y, place x, y]); this dataset's goal has "
                          f"{dataset_goal_size(info)} values")
    return BLOCK_STRIDE * dataset_max_blocks(info)


def _check_tool_action_source(src: Path, info: dict) -> None:
    names = info["features"].get(ACTION, {}).get("names")
    if list(names or []) != list(ACTION_NAMES):
        raise ConfigError(f"{src}: tool-space actions are computed from joint-target actions named "
                          f"{list(ACTION_NAMES)}; this dataset's action is named {names}")


def with_truth(info: dict, src: Path | str = "") -> dict:
    """``info`` with TRUTH_KEY's feature as environment_state (and TRUTH_KEY gone); ConfigError without one."""
    feats = info["features"]
    if TRUTH_KEY not in feats:
        raise ConfigError(f"{src}: --env_state=truth needs {TRUTH_KEY} (the simulator's truth that a perceived-state "
                          f"recording keeps), which this dataset lacks: a real-arm or truth-state recording")
    out = {k: v for k, v in feats.items() if k != TRUTH_KEY}
    out[ENV_STATE_KEY] = feats[TRUTH_KEY]
    return {**info, "features": out}


def _swap_truth_columns(table, prefix: str = ""):
    """A parquet table with ``{prefix}TRUTH_KEY...`` columns renamed to ``{prefix}ENV_STATE_KEY...`` (the old
    environment_state columns dropped)."""
    old = [c for c in table.column_names if c.startswith(prefix + ENV_STATE_KEY)]
    table = table.drop(old)
    return table.rename_columns([prefix + ENV_STATE_KEY + c[len(prefix + TRUTH_KEY):]
                                 if c.startswith(prefix + TRUTH_KEY) else c for c in table.column_names])


def _env_names_after(info: dict, tool_state: bool, near_field: bool, grasp_state: bool) -> list[str]:
    """environment_state's feature names in the view: the tool features (re)computed and the grasp poses appended
    as asked."""
    names = [str(n) for n in info["features"].get(ENV_STATE_KEY, {}).get("names") or []]
    blocks, goal = dataset_max_blocks(info), dataset_goal_size(info)
    if tool_state:
        names = names[:len(names) - recorded_tool_columns(info)] + tool_state_names(blocks, goal, near_field)
    if grasp_state:
        from rx200_learn.envs.grasp_state import grasp_state_names

        names += grasp_state_names(blocks, goal)
    return names


def _with_tool_state(table, max_blocks: int, goal_size: int, recorded: int, near_field: bool):
    """The data table with the tool features (and their near-field group) at the end of each frame's
    environment_state, in place of the ``recorded`` tool values it ends with (the perceived layout's: recomputed by
    the same function, so identical)."""
    import numpy as np
    import pyarrow as pa

    state = np.asarray(table.column(STATE_KEY).to_pylist(), np.float32)
    env = np.asarray(table.column(ENV_STATE_KEY).to_pylist(), np.float32)
    env = env[:, :env.shape[1] - recorded]
    plain = env[:, :BLOCK_STRIDE * max_blocks + goal_size]  # the block slots and the goal
    wide = np.concatenate([env, tool_features(state, plain, max_blocks, near_field)], axis=1)
    column = pa.array(list(wide), type=table.schema.field(ENV_STATE_KEY).type)
    return table.set_column(table.column_names.index(ENV_STATE_KEY), ENV_STATE_KEY, column), wide


def _with_grasp_state(table, max_blocks: int, goal_size: int):
    """The data table with the grasp-pose features appended to each frame's environment_state (read from its block
    slots and goal vector)."""
    import numpy as np
    import pyarrow as pa

    from rx200_learn.envs.grasp_state import grasp_state

    env = np.asarray(table.column(ENV_STATE_KEY).to_pylist(), np.float32)
    wide = np.concatenate([env, grasp_state(env[:, :BLOCK_STRIDE * max_blocks + goal_size], max_blocks)], axis=1)
    column = pa.array(list(wide), type=table.schema.field(ENV_STATE_KEY).type)
    return table.set_column(table.column_names.index(ENV_STATE_KEY), ENV_STATE_KEY, column), wide


def _with_tool_action(table):
    """The data table with each frame's action as the tool pose it commands (rx200_learn.envs.tool_action)."""
    import numpy as np
    import pyarrow as pa

    from rx200_learn.envs.tool_action import tool_from_joint_actions

    tool = tool_from_joint_actions(np.asarray(table.column(ACTION).to_pylist(), np.float64)).astype(np.float32)
    column = pa.array(list(tool), type=table.schema.field(ACTION).type)
    return table.set_column(table.column_names.index(ACTION), ACTION, column), tool


def _with_goal_action(table, goal_start: int, cubes):
    """The data table with each frame's action as the goal-relative tool action (rx200_learn.envs.tool_action),
    read against the goal points of the frame's environment_state, the pick phase labelled episode by episode, and
    its environment_state with the goal's cubes first (``cubes``: the GoalCubesLayout, rx200_learn.envs.goal_cubes).
    Returns (table, actions, environment_state)."""
    import numpy as np
    import pyarrow as pa

    from rx200_learn.envs.goal_cubes import goal_cubes_first
    from rx200_learn.envs.tool_action import goal_from_joint_actions, pick_phase

    actions = np.asarray(table.column(ACTION).to_pylist(), np.float64)
    env = goal_cubes_first(np.asarray(table.column(ENV_STATE_KEY).to_pylist(), np.float32), cubes)
    env_column = pa.array(list(env), type=table.schema.field(ENV_STATE_KEY).type)
    table = table.set_column(table.column_names.index(ENV_STATE_KEY), ENV_STATE_KEY, env_column)
    goal = env[:, goal_start:goal_start + 4].astype(np.float64)
    episodes = np.asarray(table.column("episode_index").to_pylist())
    phase = np.ones(len(actions))
    for e in np.unique(episodes):
        rows = np.flatnonzero(episodes == e)
        phase[rows] = pick_phase(actions[rows], goal[rows])
    out = goal_from_joint_actions(actions, goal, phase).astype(np.float32)
    kind = table.schema.field(ACTION).type  # a list of float32; a fixed-size one (one writer's file) of 6 values
    if pa.types.is_fixed_size_list(kind) and kind.list_size != out.shape[1]:
        kind = pa.list_(kind.value_type)
    column = pa.array(list(out), type=kind)
    return table.set_column(table.column_names.index(ACTION), ACTION, column), out, env


def _with_move_end_actions(table):
    """The data table with each frame's joint targets those at the end of its move, episode by episode
    (rx200_learn.training.labels; an episode's frames are contiguous and in one file, as LeRobot writes them)."""
    import numpy as np
    import pyarrow as pa

    from rx200_learn.training.labels import move_end_actions

    actions = np.asarray(table.column(ACTION).to_pylist(), np.float32)
    episodes = np.asarray(table.column("episode_index").to_pylist())
    out = actions.copy()
    for e in np.unique(episodes):
        rows = np.flatnonzero(episodes == e)
        out[rows] = move_end_actions(actions[rows])
    column = pa.array(list(out), type=table.schema.field(ACTION).type)
    return table.set_column(table.column_names.index(ACTION), ACTION, column), out


def _episode_stats_columns(table, key: str, values_by_episode: dict):
    """The episodes table with its ``key`` stats columns recomputed from the rewritten frames."""
    import numpy as np
    import pyarrow as pa
    from lerobot.datasets.compute_stats import get_feature_stats

    prefix = f"stats/{key}/"
    rows = [get_feature_stats(values_by_episode[int(e)], axis=0, keepdims=False)
            for e in table.column("episode_index").to_pylist()]
    for name in [c for c in table.column_names if c.startswith(prefix)]:
        stat = name[len(prefix):]
        values = pa.array([np.asarray(r[stat]).ravel().tolist() for r in rows], type=table.schema.field(name).type)
        table = table.set_column(table.column_names.index(name), name, values)
    return table


def lowdim_view(src: str | Path, dst: str | Path, tool_state: bool = False, near_field: bool = False,
                truth: bool = False, tool_action: bool = False, grasp_state: bool = False,
                move_end: bool = False, goal_action: bool = False) -> Path:
    """Write (or reuse, when ``src`` has not changed since) a copy of ``src`` without video features at ``dst``;
    with ``tool_state`` the tool features are appended to environment_state, with ``near_field`` (which needs
    ``tool_state``) their near-field group too, with ``truth`` the simulator's truth is environment_state, with
    ``tool_action`` each action is the tool pose it commands, with ``grasp_state`` the grasp-pose features are
    appended last, with ``move_end`` each frame is labelled with the joint targets at the end of its move, with
    ``goal_action`` each action is the goal-relative tool action (module docstring)."""
    import numpy as np
    import pyarrow.parquet as pq

    src, dst = Path(src), Path(dst)
    check_near_field(tool_state, near_field)
    if not is_dataset(src):
        raise ConfigError(f"{src}: not a LeRobot dataset (no meta/info.json)")
    if tool_action and goal_action:
        raise ConfigError("tool-space and goal-relative actions are two action spaces: ask for one")
    fingerprint = _fingerprint(src, tool_state, near_field, truth, tool_action, grasp_state, move_end, goal_action)
    note = dst / VIEW_NOTE
    if note.is_file() and json.loads(note.read_text()) == fingerprint:
        return dst
    if dst.exists():
        if not note.is_file():
            raise ConfigError(f"{dst} exists and is not a dataset view written here; remove it or pick another path")
        shutil.rmtree(dst)
    info = json.loads((src / "meta" / "info.json").read_text())
    if truth:
        info = with_truth(info, src)
    if tool_action or goal_action:
        _check_tool_action_source(src, info)
    if goal_action:
        goal_start = _check_goal_action_source(src, info)
    max_blocks = _check_tool_source(src, info) if tool_state else 0
    recorded_tool = recorded_tool_columns(info) if tool_state else 0
    if grasp_state:
        grasp_blocks, goal_size = _check_grasp_source(src, info), dataset_goal_size(info)
    if tool_state or grasp_state or goal_action:  # environment_state's names in the view (sources checked above)
        env_names = _env_names_after(info, tool_state, near_field, grasp_state)
    if goal_action:
        from rx200_learn.envs.goal_cubes import GoalCubesLayout

        cubes = GoalCubesLayout.from_names(env_names)
    videos = [k for k, f in info["features"].items() if f.get("dtype") == "video"]
    tmp = dst.with_name(dst.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    files = sorted(p for p in src.rglob("*") if p.is_file())
    rewritten = {key: {} for key, on in ((ENV_STATE_KEY, tool_state or grasp_state or goal_action),
                                         (ACTION, tool_action or move_end or goal_action)) if on}
    rewrite_data = tool_state or truth or tool_action or grasp_state or move_end or goal_action  # frames change

    def is_frames(rel: Path) -> bool:
        return rel.parts[0] == "data" and rel.suffix == ".parquet"

    for path in files:  # data first: the episodes' stats are recomputed from the rewritten frames
        rel = path.relative_to(src)
        if not (rewrite_data and is_frames(rel)):
            continue
        table = pq.read_table(path)
        if truth:
            table = _swap_truth_columns(table)
        new = {}
        if tool_state:
            table, new[ENV_STATE_KEY] = _with_tool_state(table, max_blocks, dataset_goal_size(info), recorded_tool,
                                                         near_field)
        if grasp_state:
            table, new[ENV_STATE_KEY] = _with_grasp_state(table, grasp_blocks, goal_size)
        if move_end:  # before the tool-space conversion: the tool pose of each move's end
            table, new[ACTION] = _with_move_end_actions(table)
        if tool_action:
            table, new[ACTION] = _with_tool_action(table)
        if goal_action:
            table, new[ACTION], new[ENV_STATE_KEY] = _with_goal_action(table, goal_start, cubes)
        episodes = np.asarray(table.column("episode_index").to_pylist())
        for key, values in new.items():
            rewritten[key].update({int(e): values[episodes == e] for e in np.unique(episodes)})
        (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, tmp / rel)
    for path in files:
        rel = path.relative_to(src)
        if rel.parts[0] == "videos" or rel.as_posix() in ("meta/info.json", "meta/stats.json") or (
                rewrite_data and is_frames(rel)):
            continue
        if rel.parts[:2] == ("meta", "episodes") and path.suffix == ".parquet":
            table = pq.read_table(path)
            keep = [c for c in table.column_names if not any(c.startswith((f"videos/{k}/", f"stats/{k}/"))
                                                             for k in videos)]
            table = table.select(keep)
            if truth:
                table = _swap_truth_columns(table, "stats/")
            for key, by_episode in rewritten.items():
                table = _episode_stats_columns(table, key, by_episode)
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(table, tmp / rel)
        else:
            _link_or_copy(path, tmp / rel)
    info["features"] = {k: f for k, f in info["features"].items() if k not in videos}
    if tool_state or grasp_state:
        feature = info["features"][ENV_STATE_KEY]
        feature["names"] = env_names
        feature["shape"] = [len(feature["names"])]
    if tool_action:
        from rx200_learn.envs.tool_action import TOOL_ACTION_NAMES

        info["features"][ACTION]["names"] = list(TOOL_ACTION_NAMES)
    if goal_action:
        from rx200_learn.envs.tool_action import GOAL_ACTION_NAMES

        info["features"][ACTION]["names"] = list(GOAL_ACTION_NAMES)
        info["features"][ACTION]["shape"] = [len(GOAL_ACTION_NAMES)]
    (tmp / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    stats_path = src / "meta" / "stats.json"
    if stats_path.is_file():
        stats = {k: v for k, v in json.loads(stats_path.read_text()).items() if k not in videos}
        if truth:
            stats[ENV_STATE_KEY] = stats.pop(TRUTH_KEY)
        if rewritten:
            from lerobot.datasets.compute_stats import get_feature_stats

            for key, by_episode in rewritten.items():
                every = np.concatenate([by_episode[e] for e in sorted(by_episode)])
                stats[key] = {k: np.asarray(v).tolist()
                              for k, v in get_feature_stats(every, axis=0, keepdims=False).items()}
        if ENV_STATE_KEY in stats:
            env = stats[ENV_STATE_KEY]
            env["std"] = np.maximum(np.asarray(env["std"], float), ENV_STD_FLOOR).tolist()
        (tmp / "meta" / "stats.json").write_text(json.dumps(stats, indent=4))
    (tmp / VIEW_NOTE).write_text(json.dumps(fingerprint))
    tmp.rename(dst)
    return dst
