"""The code and the README speak of the product only: no issue numbers or contract items of the project's
history, no links to files outside the repository (a clone holds only its own files), no TODO or XXX left behind."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".json", ".cfg", ".txt", ""}
PATTERNS = {
    "an issue number or an issue's wording": re.compile(r"\bissue('s)?\b|\bissues\b|(?<![\w&])#\d+\b", re.I),
    "a contract item": re.compile(r"\bcontract\b|\bcontract-\d|\bthe contracts\b", re.I),
    "a file outside the repository": re.compile(r"\.\./shared|\bshared/reference\b|\breference/[\w-]+\.md\b"),
    "a link outside the repository": re.compile(r"https?://"),
    "a note left behind": re.compile(r"\bTODO\b|\bXXX\b|\bFIXME\b"),
}


def product_files() -> list[Path]:
    """Every text file of the product: the top-level README and pyproject, and what the shipped folders hold."""
    files = [ROOT / "README.md", ROOT / "pyproject.toml"]
    for top in ("spgc_drone", "sim", "missions", "tests", ".ci"):
        for path in sorted((ROOT / top).rglob("*")):
            if not path.is_file() or path.suffix not in TEXT_SUFFIXES or "__pycache__" in path.parts:
                continue
            if path == Path(__file__).resolve():
                continue
            files.append(path)
    return files


def test_the_product_text_names_no_issue_contract_outside_file_link_or_note():
    found = []
    for path in product_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # a binary file (a corpus case of bad bytes)
        for n, line in enumerate(text.splitlines(), 1):
            for what, pattern in PATTERNS.items():
                if pattern.search(line):
                    found.append(f"{path.relative_to(ROOT)}:{n}: {what}: {line.strip()[:100]}")
    assert not found, "\n".join(found)
