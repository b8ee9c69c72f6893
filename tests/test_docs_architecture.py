"""docs/ARCHITECTURE.md cannot go stale: its ```python blocks run, in order, in one namespace."""

from __future__ import annotations

import re
from pathlib import Path

PAGE = Path(__file__).resolve().parents[1] / "docs" / "ARCHITECTURE.md"
BLOCK = re.compile(r"^```python\n(.*?)^```", re.M | re.S)


def blocks(text: str) -> list[str]:
    return BLOCK.findall(text)


def test_snippet_extractor_sees_every_python_block():
    text = PAGE.read_text()
    fences = re.findall(r"^```python$", text, re.M)
    assert len(blocks(text)) == len(fences) >= 6


def test_architecture_page_code_runs():
    ns: dict = {"__name__": "architecture_doc"}
    for i, code in enumerate(blocks(PAGE.read_text()), start=1):
        exec(compile(code, f"{PAGE.name} python block {i}", "exec"), ns)


def test_runner_fails_on_a_stale_block():
    # The runner is able to fail: the old page's `p.k72` line raises.
    stale = "```python\nfrom gear_env.params import ModelParams\nModelParams().k72\n```\n"
    try:
        for code in blocks(stale):
            exec(code, {})
    except AttributeError:
        return
    raise AssertionError("a stale snippet ran")
