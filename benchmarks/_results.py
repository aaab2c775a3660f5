"""Shared by the benchmark scripts: write a result as JSON (creating the folder) and echo it."""

from __future__ import annotations

import json
from pathlib import Path


def write_result(result: dict, output: str | Path) -> Path:
    path = Path(output)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(result, indent=2)
    path.write_text(text)
    print(text)
    return path
