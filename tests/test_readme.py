"""The README's Python examples run as written and produce what they say."""

from __future__ import annotations

import json
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)


def test_every_python_example_runs(tmp_path, monkeypatch, capsys):
    blocks = _python_blocks()
    assert len(blocks) >= 2  # one per model
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        exec(compile(block, str(README), "exec"), {})
    printed = capsys.readouterr().out
    assert "balanced" in printed and "omega" in printed
    for name in ("stability.png", "stability.csv", "response.csv"):
        assert (tmp_path / name).stat().st_size > 100, name
    assert json.loads((tmp_path / "mu.json").read_text())["mu"] > 0
