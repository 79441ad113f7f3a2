"""`viper plan -o FILE`: a plan file that cannot be written is refused before the planning
(it took seconds to minutes and was then lost), naming the option and the reason; a missing
folder is made when the plan is written."""
from pathlib import Path

import pytest

from controller.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
RECIPE = str(ROOT / "config" / "recipes" / "stepped_block.yaml")
CELL = str(ROOT / "config" / "cells" / "sim.yaml")


@pytest.fixture
def no_planning(monkeypatch):
    """Fails the test if the planner is reached."""
    import planner.coverage

    def refuse(*a, **k):
        raise AssertionError("planning started although the output cannot be written")
    monkeypatch.setattr(planner.coverage, "plan_recipe", refuse)


@pytest.mark.parametrize("case", ["under_a_file", "a_folder"])
def test_unwritable_output_refused_before_planning(tmp_path, capsys, no_planning, case):
    blocker = tmp_path / "notes.txt"
    blocker.write_text("keep me\n")
    out = blocker / "plan.yaml" if case == "under_a_file" else tmp_path
    code = main(["plan", RECIPE, "--cell", CELL, "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"-o {out}" in err and "nothing planned" in err
    assert ("is a file" in err) if case == "under_a_file" else ("it is a folder" in err)
    assert blocker.read_text() == "keep me\n"


def test_existing_writable_plan_file_left_as_it_was_by_the_check(tmp_path):
    from controller.cli.plan import _unwritable_output
    out = tmp_path / "plan.yaml"
    out.write_text("old plan\n")
    before = out.stat().st_mtime_ns
    assert _unwritable_output(str(out)) is None
    assert out.read_text() == "old plan\n" and out.stat().st_mtime_ns == before
    assert _unwritable_output(str(tmp_path / "new" / "deeper" / "plan.yaml")) is None
    assert not (tmp_path / "new").exists()          # the check makes nothing
