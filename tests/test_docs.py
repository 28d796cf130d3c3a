"""The documentation: docs/environment.md is what ``python -m abs_env.card`` generates now, every
Python code block of README.md and docs/environment.md runs, and every relative link resolves.
The files are read at test time (README.md is edited by others)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CODE_FILES = ("README.md", "docs/environment.md")
BLOCK_TIMEOUT = 300  # s: the README block trains PPO for a few hundred steps; 120 s ran out on a loaded machine
BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```", re.S | re.M)
LINK = re.compile(r"\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def python_blocks() -> list[tuple[str, int, str]]:
    """(file, line, code) of every ```python block of CODE_FILES."""
    out = []
    for name in CODE_FILES:
        path = ROOT / name
        if not path.exists():
            continue
        text = path.read_text(encoding="utf-8")
        for m in BLOCK.finditer(text):
            out.append((name, text.count("\n", 0, m.start()) + 1, m.group(1)))
    return out


def test_environment_card_is_generated_from_the_docstrings():
    from abs_env import card

    expected = card.page()
    actual = (ROOT / "docs" / "environment.md").read_text(encoding="utf-8")
    assert actual == expected, "docs/environment.md is stale: run `python -m abs_env.card > docs/environment.md`"


def test_card_covers_every_keyword_and_scenario():
    from abs_env import card, scenarios

    text = card.page()
    for name in [*card.inspect.signature(card.ABSCore.__init__).parameters, "render_mode"]:
        if name not in card.CORE_ONLY:
            assert f"| `{name}` |" in text, name
    for name, _ in scenarios.describe():
        assert f"| `{name}` |" in text, name


@pytest.mark.parametrize("where,line,code", [pytest.param(*b, id=f"{b[0]}:{b[1]}") for b in python_blocks()])
def test_python_code_block_runs(where, line, code):
    """Each block in a fresh interpreter at the repository root (about 3-8 s each with the JIT cache warm)."""
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    try:
        proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                              timeout=BLOCK_TIMEOUT)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{where}:{line}: the python block ran past {BLOCK_TIMEOUT} s:\n" + "\n".join(code.splitlines()[:5]))
    if proc.returncode != 0:
        head = "\n".join(code.splitlines()[:5])
        pytest.fail(f"{where}:{line}: the python block failed (exit {proc.returncode}):\n{head}\n...\n"
                    f"stderr:\n{proc.stderr[-4000:]}")


def relative_links() -> list[tuple[str, str]]:
    """(file, target) of every relative Markdown link ](path) in README.md and docs/*.md."""
    out = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        if not path.exists():
            continue
        text = path.read_text(encoding="utf-8")
        text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)  # links inside code blocks are code
        for target in LINK.findall(text):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith("#"):
                continue  # a URL (http:, mailto:) or an anchor in the same page
            out.append((str(path.relative_to(ROOT)), target))
    return out


def test_relative_links_resolve():
    missing = []
    for where, target in relative_links():
        file = target.split("#", 1)[0]
        if file and not ((ROOT / where).parent / file).exists():
            missing.append(f"{where}: ]({target})")
    assert not missing, "links to missing files:\n" + "\n".join(missing)
