"""The README and the docs pages cannot go stale: their code blocks run.

- Every ```python block of README.md and of each docs/*.md page runs, in order, each
  page in its own namespace (docs/ARCHITECTURE.md has its own runner,
  tests/test_docs_architecture.py, so it is not run twice). A block whose first line is
  ``# Gymnasium 1.x only`` runs only where the native vector env exists
  (``gear_env._compat.NATIVE_VECTOR``); everywhere else it is skipped, and says why.
- Every command of the README's ```bash blocks runs, from a scratch directory with
  ``train.py`` linked in, except those in ``NOT_RUN`` (the install, the test suite itself).
  Those commands train and score agents, so they are marked ``slow`` (``pytest -m slow``).
- Blocks that only show something are fenced ```text (or ```bash on a docs page: the
  docs pages' shell blocks are shown, not run).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from gear_env._compat import NATIVE_VECTOR

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *(p for p in sorted((ROOT / "docs").glob("*.md")) if p.name != "ARCHITECTURE.md")]
PYTHON = re.compile(r"^```python\n(.*?)^```", re.M | re.S)
BASH = re.compile(r"^```bash\n(.*?)^```", re.M | re.S)
VECTOR_ONLY = "# Gymnasium 1.x only"

#: README commands that are not run here, and why.
NOT_RUN = {
    'pip install -e ".[dev]"': "the install this test runs in",
    "pytest": "the test suite itself",
}


def python_blocks(text: str) -> list[str]:
    return PYTHON.findall(text)


def bash_commands(text: str) -> list[str]:
    """The commands of every ```bash block: comments dropped, ``\\`` continuations joined."""
    commands = []
    for block in BASH.findall(text):
        for line in block.replace("\\\n", " ").splitlines():
            cmd = re.split(r"\s+#", line)[0].strip()
            if cmd:
                commands.append(" ".join(cmd.split()))
    return commands


def test_extractors_see_every_block():
    for page in PAGES:
        text = page.read_text()
        assert len(python_blocks(text)) == len(re.findall(r"^```python$", text, re.M)), page.name
    readme = README.read_text()
    assert len(python_blocks(readme)) >= 2
    cmds = bash_commands(readme)
    assert set(NOT_RUN) <= set(cmds)
    assert any(c.startswith("python train.py") for c in cmds)
    assert any(c.startswith("python -m agents.evaluate") for c in cmds)


def test_readme_is_a_front_door():
    assert len(README.read_text().splitlines()) <= 200


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_python_blocks_run(page, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # a block that writes a file writes it here
    ns: dict = {"__name__": f"doc_{page.stem}"}
    for i, code in enumerate(python_blocks(page.read_text()), start=1):
        if code.startswith(VECTOR_ONLY) and not NATIVE_VECTOR:
            continue  # the native vector env needs Gymnasium 1.x (docs/ENV.md)
        exec(compile(code, f"{page.name} python block {i}", "exec"), ns)


def test_runner_fails_on_a_stale_block():
    stale = "```python\nfrom gear_env.params import ModelParams\nModelParams().k72\n```\n"
    with pytest.raises(AttributeError):
        for code in python_blocks(stale):
            exec(code, {})


@pytest.mark.slow
def test_readme_commands_run(tmp_path):
    (tmp_path / "train.py").symlink_to(ROOT / "train.py")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    for cmd in bash_commands(README.read_text()):
        if cmd in NOT_RUN:
            continue
        argv = shlex.split(cmd)
        if argv[0] == "python":
            argv[0] = sys.executable
        run = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True,
                             timeout=1800)
        assert run.returncode == 0, f"{cmd}\n{run.stderr[-2000:]}"
        if "--json" in argv:  # the last line of stdout is one JSON object with the score
            assert 0 <= json.loads(run.stdout.strip().splitlines()[-1])["regular_fraction"] <= 1
