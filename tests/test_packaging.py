"""The distribution's metadata, licence and citation agree with each other and the README."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
#: the source the model implements, cited by its title only (its copy names no author)
SOURCE_TITLE = "Modeling of blade cutting of viscoelastic biomaterials"


def test_licence_is_the_declared_one():
    text = (ROOT / "LICENSE").read_text()
    assert PROJECT["license"] == "MIT" and text.startswith("MIT License")
    assert "Copyright (c)" in text and "BladeCut contributors" in text


def test_citation_matches_the_project_and_cites_the_source_by_title():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == PROJECT["version"] and cff["license"] == PROJECT["license"]
    assert cff["authors"] == [{"name": "BladeCut contributors"}]
    (source,) = cff["references"]
    assert source["title"] == SOURCE_TITLE and source["type"] == "thesis"
    assert source["authors"] == [{"name": "anonymous"}]  # no invented author
    assert SOURCE_TITLE in (ROOT / "README.md").read_text().replace("\n", " ")


def test_python_classifiers_within_requires_python():
    low = tuple(int(p) for p in PROJECT["requires-python"].removeprefix(">=").split("."))
    versions = [tuple(int(p) for p in c.rsplit(" ", 1)[1].split("."))
                for c in PROJECT["classifiers"]
                if re.fullmatch(r"Programming Language :: Python :: 3\.\d+", c)]
    assert versions and min(versions) == low and versions == sorted(versions)


def test_readme_starts_with_the_two_command_quick_start():
    text = (ROOT / "README.md").read_text()
    first_section = re.search(r"^## (.+)$", text, re.M).group(1)
    assert first_section == "Quick start"
    block = text.split("```bash", 1)[1].split("```", 1)[0]
    assert [line.split()[:2] for line in block.strip().splitlines()] == [["make", "run"],
                                                                         ["make", "test"]]
