"""Static checks: no unused imports or names, no undefined names, anywhere in the project."""

from pathlib import Path

from pyflakes.api import checkPath
from pyflakes.reporter import Reporter

ROOT = Path(__file__).resolve().parents[1]


class _Collect(Reporter):
    def __init__(self):
        self.messages: list[str] = []

    def unexpectedError(self, filename, msg):
        self.messages.append(f"{filename}: {msg}")

    def syntaxError(self, filename, msg, lineno, offset, text):
        self.messages.append(f"{filename}:{lineno}: {msg}")

    def flake(self, message):
        self.messages.append(str(message))


def test_pyflakes_is_clean():
    report = _Collect()
    for package in ("abs_env", "estimators", "agents", "tests"):
        for path in sorted((ROOT / package).rglob("*.py")):
            checkPath(str(path), report)
    assert not report.messages, "\n".join(report.messages)
