"""`viper hmi` refuses what it cannot serve before it opens anything."""
from __future__ import annotations

from controller.cli.main import main


def test_a_postgresql_store_is_refused_with_the_reason_and_no_password(capsys, tmp_path):
    assert main(["hmi", "--db", "postgresql://viper:s3cret@127.0.0.1:5432/results"]) == 2
    err = capsys.readouterr().err
    assert "viper hmi takes a SQLite results file" in err and "s3cret" not in err and "Traceback" not in err


def test_db_is_read_as_the_store_reads_it(capsys, tmp_path, monkeypatch):
    """sqlite:///PATH is the file PATH (the users file goes beside it); an unknown scheme is the
    store's own one-line refusal."""
    import io
    monkeypatch.setattr("sys.stdin", io.StringIO("pw-12345678\n"))
    assert main(["hmi", "--db", f"sqlite:///{tmp_path}/r/viper.db", "--add-user", "op", "--role", "operator"]) == 0
    assert (tmp_path / "r" / "hmi_users.json").is_file()
    assert main(["hmi", "--db", "ftp://host/x"]) == 2
    assert "unknown results-store URL scheme 'ftp'" in capsys.readouterr().err
