"""phyllo's CSV tables as column dicts (``{"column": [values…]}``), which
``pandas.DataFrame(...)`` takes as they are.

A column whose every non-empty cell is an integer holds ``int``; one whose cells are numbers
holds ``float`` (an empty cell is ``nan``); any other column holds ``str`` (an empty cell is
``None``). Lines starting with ``#`` before the header are comments.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Dict, List, Union

Columns = Dict[str, List[object]]


def _convert(cells: List[str]) -> List[object]:
    filled = [c for c in cells if c != ""]
    if not filled:
        return [None] * len(cells)
    try:
        ints = [int(c) for c in filled]
        if all(c.lstrip("-").isdigit() for c in filled):
            it = iter(ints)
            return [next(it) if c != "" else math.nan for c in cells]
    except ValueError:
        pass
    try:
        return [float(c) if c != "" else math.nan for c in cells]
    except ValueError:
        return [c if c != "" else None for c in cells]


def parse_csv(text: str) -> Columns:
    """A CSV text as a column dict."""
    lines = text.splitlines(keepends=True)
    start = 0
    while start < len(lines) and lines[start].startswith("#"):
        start += 1
    rows = list(csv.reader(io.StringIO("".join(lines[start:]))))
    if not rows:
        return {}
    header, body = rows[0], rows[1:]
    return {
        name: _convert([r[i] if i < len(r) else "" for r in body]) for i, name in enumerate(header)
    }


def read_csv(path: Union[str, Path]) -> Columns:
    """A CSV file as a column dict."""
    return parse_csv(Path(path).read_text(encoding="utf-8"))
