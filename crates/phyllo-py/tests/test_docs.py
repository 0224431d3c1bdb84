"""The examples of docs/python.md run as written, in order, from the repository root."""

from __future__ import annotations

import os
import re

from conftest import ROOT


def test_the_docs_examples_run(capsys):
    text = (ROOT / "docs" / "python.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 8, len(blocks)
    namespace: dict = {"__name__": "docs_example"}
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        for i, block in enumerate(blocks):
            exec(compile(block, f"docs/python.md block {i + 1}", "exec"), namespace)
    finally:
        os.chdir(cwd)
    printed = capsys.readouterr().out
    # The figures the examples print are those the tests check elsewhere.
    assert "bad-2.0:" in printed and "patches," in printed and "stereo RMS (px):" in printed
    assert "max_zenit_deg" in printed
    assert namespace["cal"].summary["stereo"]["rms_px"] < 0.5
    assert namespace["m"]["discs"]["status"] == ["VALID"]
    assert (namespace["plots"] / "zenith.png").stat().st_size > 1000
