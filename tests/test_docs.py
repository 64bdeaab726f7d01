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
