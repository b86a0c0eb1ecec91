"""Release hygiene: the version has one source (the package metadata), and the citation,
the changelog and the command line agree with it."""

from __future__ import annotations

import importlib.metadata
import re
import tomllib
from pathlib import Path

import yaml
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]


def test_version_comes_from_the_package_metadata():
    import rlvsim
    from rlvsim.cli import app

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert importlib.metadata.version("rlvsim") == declared == rlvsim.__version__
    out = CliRunner().invoke(app, ["--version"])
    assert out.exit_code == 0 and out.output.strip() == f"rlvsim {declared}"


def test_citation_names_this_version_and_the_paper():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert str(cff["version"]) == importlib.metadata.version("rlvsim")
    paper = cff["references"][0]
    assert paper["title"].startswith("Attitude controller design for reusable launch vehicles")
    assert [a["family-names"] for a in paper["authors"]] == ["Mao", "Dou", "Zong", "Ding"]


def test_changelog_follows_keep_a_changelog():
    text = (ROOT / "CHANGELOG.md").read_text()
    versions = re.findall(r"^## \[([^\]]+)\]", text, flags=re.M)
    assert versions[0] == "Unreleased"
    assert importlib.metadata.version("rlvsim") in versions
    sections = set(re.findall(r"^### (\w+)", text, flags=re.M))
    assert sections <= {"Added", "Changed", "Deprecated", "Removed", "Fixed", "Security"}, sections


def _requirement_names(extra: str, extras: dict) -> set[str]:
    """The distributions an extra brings, its references to rlvsim's other extras followed."""
    names: set[str] = set()
    for req in extras[extra]:
        name = re.match(r"[A-Za-z0-9_.-]+", req).group(0).lower()
        if name == "rlvsim":
            for other in re.search(r"\[(.*)\]", req).group(1).split(","):
                names |= _requirement_names(other.strip(), extras)
        else:
            names.add(name)
    return names


def test_the_dev_extra_brings_the_checks_pre_commit_and_the_docs_tools():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    dev = _requirement_names("dev", extras)
    assert {"ruff", "mypy", "pre-commit", "pytest", "sphinx", "sphinx-gallery", "myst-parser"} <= dev
    # the hooks run the ruff the lint extra pins
    pinned = next(r for r in extras["lint"] if r.startswith("ruff=="))
    assert f'additional_dependencies: ["{pinned}"]' in (ROOT / ".pre-commit-config.yaml").read_text()
