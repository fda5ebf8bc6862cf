"""CI runs the linters and the type checker before exactly the README's test command."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _readme_test_command() -> str:
    block = re.search(r"## Quick start.*?```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert block, "README has a Quick start code block"
    return block[1].splitlines()[1]


def test_ci_runs_ruff_mypy_then_the_readme_test_command():
    lines = [ln for ln in (ROOT / ".ci" / "run").read_text().splitlines() if ln and not ln.startswith("#")]
    command = _readme_test_command()
    assert "pytest" in command and lines[-1] == command
    ruff = lines.index(".venv/bin/ruff check spgc_drone sim tests")
    mypy = lines.index(".venv/bin/mypy")
    assert "set -euo pipefail" in lines and ruff < mypy < len(lines) - 1  # a lint or type error fails CI


def test_complexity_rule_is_on():
    text = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'select = \[[^\]]*"C90"', text)
    assert re.search(r"\[tool\.ruff\.lint\.mccabe\]\nmax-complexity = 12", text)
    assert "[tool.mypy]" in text and '"mypy' in text
