"""`viper hmi` refuses what it cannot serve before it opens anything."""
from __future__ import annotations

from controller.cli.main import main


def test_a_postgresql_store_is_refused_with_the_reason_and_no_password(capsys, tmp_path):
    assert main(["hmi", "--db", "postgresql://viper:s3cret@127.0.0.1:5432/results"]) == 2
    err = capsys.readouterr().err
    assert "viper hmi takes a SQLite results file" in err and "s3cret" not in err and "Traceback" not in err
