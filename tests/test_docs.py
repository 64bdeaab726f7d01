"""The docs a newcomer reads first: README is a short guide (no issue numbers, no dated
timings), the CHANGELOG's newest version is the package's, and every link in README resolves."""

from __future__ import annotations

import re
from importlib.metadata import version

from conftest import REPO


def test_readme_is_a_short_guide_without_history():
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    assert not re.search(r"\bissues? #?\d+", text, re.I), "issue numbers belong in CHANGELOG.md"
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b", text), "dated numbers belong in docs/results/"


def test_the_changelogs_newest_version_is_the_packages():
    first = re.search(r"^## (\d+\.\d+\.\d+)", (REPO / "CHANGELOG.md").read_text(), re.M)
    assert first and first.group(1) == version("simscenes")


def test_every_relative_link_of_readme_resolves():
    text = (REPO / "README.md").read_text()
    links = [m for m in re.findall(r"\]\(([^)#\s]+)", text) if not m.startswith(("http://", "https://"))]
    assert links
    missing = [m for m in links if not (REPO / m).exists()]
    assert not missing, missing


def _paths(text: str) -> list[str]:
    """Repository paths a doc names (``simscenes/a/{b,c}.py`` expanded), of the folders kept in git."""
    out = []
    for m in re.findall(r"\b((?:simscenes|train|benchmarks|experiments|scripts|configs|tests)/[\w./{},-]*\w)", text):
        head, _, rest = m.partition("{")
        alts, _, tail = rest.partition("}")
        out += [head + a + tail for a in alts.split(",")] if rest else [m]
    return out


def test_every_path_architecture_names_exists():
    text = (REPO / "docs/ARCHITECTURE.md").read_text()
    paths = _paths(text)
    assert len(paths) > 30
    missing = sorted({p for p in paths if "NAME" not in p and not (REPO / p).exists()})  # NAME: a placeholder
    assert not missing, missing
