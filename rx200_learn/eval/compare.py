"""The work of ``rx200-compare`` (its command line: ``rx200_learn.scripts.rx200_compare``): line policies up on
identical seeds from rx200-eval output folders.

For every task/level cell the policies share: success with Wilson 95 % intervals, mean score, mean episode time
(simulated s), the commonest failure reasons, and paired differences against the first folder (seeds one solves
and the other does not, exact McNemar p). Writes compare.json, compare.md and compare.png; prints the table.
"""

from __future__ import annotations

import json
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from rx200_learn.errors import RX200Error
from rx200_learn.eval.metrics import paired, wilson_interval
from rx200_learn.eval.run import run_conditions


@dataclass
class CompareConfig:
    folders: str = ""  # rx200-eval output folders, comma-separated (A,B,...); the first is the reference
    output_dir: str = "outputs/compare"  # where compare.json, compare.md and compare.png go

    def folder_list(self) -> list[str]:
        return [f.strip() for f in self.folders.split(",") if f.strip()]


class CompareError(RX200Error, ValueError):
    """A folder that is not an rx200-eval output, or folders with nothing in common."""


def load_result(folder: str | Path) -> tuple[str, list[dict]]:
    """(policy label, episode records) of one rx200-eval output folder."""
    folder = Path(folder)
    info, eps = folder / "eval_info.json", folder / "episodes.jsonl"
    if not info.is_file() or not eps.is_file():
        raise CompareError(f"{folder}: not an rx200-eval output folder (needs eval_info.json and episodes.jsonl)")
    label = json.loads(info.read_text()).get("policy") or folder.name
    return label, [json.loads(line) for line in eps.read_text().splitlines() if line.strip()]


def _reason(text: str) -> str:
    """A failure reason with its numbers blanked, so that like failures count together."""
    text = text.split(";")[0]
    return re.sub(r"-?\d+(\.\d+)?", "#", text).strip() or "?"


def compare(folders: list[str | Path]) -> dict:
    if len(folders) < 1:
        raise CompareError("give at least one rx200-eval output folder (--folders=A,B)")
    runs, first = [], None
    for f in folders:
        label, eps = load_result(f)
        cond = run_conditions(json.loads((Path(f) / "eval_info.json").read_text()))
        first = first or cond
        if cond["max_episode_seconds"] != first["max_episode_seconds"]:
            raise CompareError(f"{f} ran with --max_episode_seconds={cond['max_episode_seconds']}, {folders[0]} with "
                               f"{first['max_episode_seconds']} (None: the task's limit); compare runs of one limit")
        if cond["realism"] != first["realism"]:
            raise CompareError(f"{f} ran with --realism={str(cond['realism']).lower()}, {folders[0]} with "
                               f"--realism={str(first['realism']).lower()} (true: the L515-like imperfect "
                               f"camera); compare runs of one camera")
        names = [r["label"] for r in runs]
        if label in names:
            label = f"{label} ({Path(f).name})"
        runs.append({"label": label, "folder": str(f), "episodes": eps})
    cells = sorted(set.intersection(*[{(e["task"], e["level"]) for e in r["episodes"]} for r in runs]))
    if not cells:
        raise CompareError("the folders share no task/level cell")
    out = {"policies": [r["label"] for r in runs], "folders": [r["folder"] for r in runs], "cells": []}
    for task, level in cells:
        cell = {"task": task, "level": level, "policies": [], "paired": []}
        by_seed = []
        for r in runs:
            eps = [e for e in r["episodes"] if e["task"] == task and e["level"] == level]
            k, n = sum(bool(e["success"]) for e in eps), len(eps)
            lo, hi = wilson_interval(k, n)
            reasons = Counter(_reason(e["reason"]) for e in eps if not e["success"])
            cell["policies"].append({
                "policy": r["label"], "n": n, "successes": k, "pc_success": 100.0 * k / n if n else 0.0,
                "wilson95": [100 * lo, 100 * hi], "avg_score": sum(e["score"] for e in eps) / max(n, 1),
                "avg_sim_seconds": sum(e["sim_seconds"] for e in eps) / max(n, 1),
                "failures": reasons.most_common(3)})
            by_seed.append({int(e["seed"]): bool(e["success"]) for e in eps})
        for r, s in zip(runs[1:], by_seed[1:], strict=True):
            cell["paired"].append({"a": runs[0]["label"], "b": r["label"], **paired(by_seed[0], s)})
        out["cells"].append(cell)
    return out


def markdown(result: dict) -> str:
    lines = ["| task / level | policy | success % | Wilson 95 % | score | sim s | top failure |",
             "|---|---|---|---|---|---|---|"]
    for c in result["cells"]:
        for p in c["policies"]:
            top = f"{p['failures'][0][0]} ({p['failures'][0][1]})" if p["failures"] else ""
            lines.append(f"| {c['task']}/level{c['level']} | {p['policy']} | {p['pc_success']:.1f} | "
                         f"{p['wilson95'][0]:.1f}-{p['wilson95'][1]:.1f} | {p['avg_score']:.3f} | "
                         f"{p['avg_sim_seconds']:.1f} | {top} |")
    pairs = [(c, d) for c in result["cells"] for d in c["paired"]]
    if pairs:
        lines += ["", "Paired on identical seeds (A = the first folder):", "",
                  "| task / level | A vs B | seeds | both | only A | only B | A - B (pts) | McNemar p |",
                  "|---|---|---|---|---|---|---|---|"]
        for c, d in pairs:
            lines.append(f"| {c['task']}/level{c['level']} | {d['a']} vs {d['b']} | {d['n']} | {d['both']} | "
                         f"{len(d['only_a'])} {_seeds(d['only_a'])} | {len(d['only_b'])} {_seeds(d['only_b'])} | "
                         f"{d['difference_pc']:+.1f} | {d['mcnemar_p']:.3g} |")
    return "\n".join(lines)


def write_report(result: dict, out: Path) -> str:
    """compare.json, compare.md and compare.png in ``out`` (created); returns the Markdown table."""
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(result)
    (out / "compare.json").write_text(json.dumps(result, indent=2))
    (out / "compare.md").write_text(md + "\n")
    plot(result, out / "compare.png")
    return md


def _seeds(seeds: list[int], k: int = 5) -> str:
    if not seeds:
        return ""
    more = f", +{len(seeds) - k}" if len(seeds) > k else ""
    return "(" + ", ".join(map(str, seeds[:k])) + more + ")"


def plot(result: dict, path: Path) -> None:
    """Grouped bars: success % per cell and policy with Wilson 95 % error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    cells = result["cells"]
    names = result["policies"]
    x = np.arange(len(cells))
    width = 0.8 / len(names)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(cells) * len(names) + 2), 4.0))
    for i, name in enumerate(names):
        ps = [next(p for p in c["policies"] if p["policy"] == name) for c in cells]
        v = np.array([p["pc_success"] for p in ps])
        lo = np.maximum(0.0, v - np.array([p["wilson95"][0] for p in ps]))
        hi = np.maximum(0.0, np.array([p["wilson95"][1] for p in ps]) - v)
        ax.bar(x + (i - (len(names) - 1) / 2) * width, v, width, yerr=[lo, hi], capsize=3, label=name)
    ax.set_xticks(x, [f"{c['task']}\nL{c['level']}" for c in cells], fontsize=8)
    ax.set_ylabel("success % (Wilson 95 %)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
