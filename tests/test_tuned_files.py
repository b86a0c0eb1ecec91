"""The tuned sections in ``tuned/`` (docs/tuning.md, "Tuned gains in the repository"): each
is a valid section of its controller, with the command that made it; each folder holds
what that command writes; and the page's tables are ``scripts/tuned_summary.py``'s output
for these files, so that a file changed without the page (or the page without the files)
fails here."""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import pandas as pd
import pytest

from rlvsim.control.registry import resolve
from rlvsim.control.tunable import controller_tunables
from rlvsim.scenario import load_scenario
from rlvsim.sim.prepare import controller_section

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "tuned" / "case2_mismatch"
SHIPPED = ("cafhc", "afhc", "ndi", "smc", "backstepping", "pid", "lqr")
summary = runpy.run_path(str(ROOT / "scripts" / "tuned_summary.py"))


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_law_has_a_tuned_section_made_by_the_command_in_its_header(name):
    folder = TUNED / name
    for f in ("tune.json", "timing.json", "heldout.csv", "heldout.md", "convergence.csv", "nominal.csv"):
        assert (folder / f).is_file(), f
    path = folder / f"{name}.toml"
    header = path.read_text().splitlines()[:2]
    cfg = json.loads((folder / "tune.json").read_text())
    assert cfg["controller"] == name and cfg["scenarios"] == ["case2_mismatch"]
    command = (
        f"rlvsim tune case2_mismatch --controller {name} --iterations 30 --heldout-first 20 "
        f"--out {folder.relative_to(ROOT)}"
    )
    assert header[1] == f"# made by: {command}"
    cls = resolve(name)
    section = controller_section(load_scenario("case2_mismatch"), cls, path)  # validates every field and unit
    shipped = controller_section(load_scenario("case2_mismatch"), cls)
    moved = [f.name for f in controller_tunables(cls) if getattr(section, f.name) != getattr(shipped, f.name)]
    assert moved, "the tuned section is the shipped one"
    held = pd.read_csv(folder / "heldout.csv")
    others = {f"best of {m}" for m in ("lbfgs", "slsqp", "nelder-mead")}  # the section is Adam's
    assert set(held["gains"]) == {"shipped", "tuned", *others}
    first = cfg["heldout_first"]
    assert first >= cfg["runs"] and set(held["run"]) == set(range(first, first + cfg["heldout"]))  # never tuned on


def test_the_pages_tables_are_the_summary_of_the_files():
    page = ROOT / "docs" / "tuning.md"
    assert summary["shown"](page) == summary["summary"](TUNED)
