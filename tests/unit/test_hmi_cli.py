"""`viper hmi` refuses what it cannot serve before it opens anything (a PostgreSQL store it
cannot reach: tests/unit/test_hmi_postgres.py)."""
from __future__ import annotations

from controller.cli.main import main


def test_db_is_read_as_the_store_reads_it(capsys, tmp_path, monkeypatch):
    """sqlite:///PATH is the file PATH (the users file goes beside it); an unknown scheme is the
    store's own one-line refusal."""
    import io
    monkeypatch.setattr("sys.stdin", io.StringIO("pw-12345678\n"))
    assert main(["hmi", "--db", f"sqlite:///{tmp_path}/r/viper.db", "--add-user", "op", "--role", "operator"]) == 0
    assert (tmp_path / "r" / "hmi_users.json").is_file()
    assert main(["hmi", "--db", "ftp://host/x"]) == 2
    assert "unknown results-store URL scheme 'ftp'" in capsys.readouterr().err
