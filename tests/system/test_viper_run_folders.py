"""Folders that cannot be made or written are bad input, refused before motion with exit 2 and the
folder named: `viper run`'s --image-dir (the part's images are saved with its decision: a failed
save would fault an inspected part), the folder of a SQLite --db, and `viper report --out`."""
from __future__ import annotations

import yaml

from controller.cli.main import main
from test_viper_run_inputs import SIM, planned  # noqa: F401  (the module's planned plan fixture)


def _run(tmp_path, planned, capsys, *extra):    # noqa: F811
    recipe, doc = planned
    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump(doc, sort_keys=False))
    capsys.readouterr()
    code = main(["run", str(recipe), "--cell", str(SIM), "--plan", str(plan), "--parts", "1", *extra])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "internal error" not in err and "running" not in out, err
    return code, err


def test_an_image_dir_that_cannot_be_made_is_refused_before_motion(tmp_path, planned, capsys):  # noqa: F811
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    db = tmp_path / "r.db"
    code, err = _run(tmp_path, planned, capsys, "--db", str(db), "--images", "all",
                     "--image-dir", str(blocker / "img"))
    assert code == 2 and f"--image-dir {blocker / 'img'}: cannot keep images there" in err, err
    assert "Nothing was moved" in err and not db.exists()


def test_no_image_check_when_no_image_is_kept_but_the_db_folder_is_named(tmp_path, planned, capsys):  # noqa: F811
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    db = blocker / "sub" / "r.db"
    code, err = _run(tmp_path, planned, capsys, "--db", str(db), "--images", "none")
    assert code == 2 and f"{db}: cannot open the results database: cannot make its folder" in err, err


def test_report_out_that_is_a_file_is_refused_before_reading(tmp_path, capsys):
    target = tmp_path / "report_file"
    target.write_text("keep me")
    code = main(["report", "--db", str(tmp_path / "missing.db"), "--out", str(target)])
    err = capsys.readouterr().err
    assert code == 2 and f"--out {target}: cannot write the report there (it is a file, not a folder)" in err, err
    assert target.read_text() == "keep me"
