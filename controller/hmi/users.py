"""The station's users: a JSON file of names, roles and scrypt password hashes.

Format (``hmi_users.json`` beside the results database unless ``--users`` says otherwise;
written with mode 0600)::

    {"users": {"alice": {"role": "operator", "salt": "<hex>", "hash": "<hex>",
                         "scrypt": {"n": 16384, "r": 8, "p": 1}}}}

Passwords are hashed with ``hashlib.scrypt`` (a memory-hard key derivation function of the
standard library) and a random 16-byte salt per user; a login compares in constant time
and an unknown user costs the same scrypt as a known one. Roles: ``operator`` (runs the
cell: the PackML commands, alarm acknowledge) and ``engineer`` (also selects the recipe
and the plan). ``viper hmi --add-user NAME --role ROLE`` adds or replaces a user.
"""
from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from common.errors import ConfigError

ROLES = ("operator", "engineer")
SCRYPT = {"n": 2 ** 14, "r": 8, "p": 1}
_DUMMY_SALT = bytes(16)


@dataclass(frozen=True)
class User:
    name: str
    role: str


def _hash(password: str, salt: bytes, params: dict) -> bytes:
    return hashlib.scrypt(password.encode("utf-8"), salt=salt, n=int(params["n"]), r=int(params["r"]),
                          p=int(params["p"]), maxmem=2 ** 26, dklen=32)


class Users:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._users: dict[str, dict] = self._read() if self.path.exists() else {}

    def _read(self) -> dict[str, dict]:
        src = str(self.path)
        try:
            doc = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise ConfigError(src, "(file)", f"cannot read the users file: {e}") from None
        users = doc.get("users") if isinstance(doc, dict) else None
        if not isinstance(users, dict):
            raise ConfigError(src, "users", "missing: a mapping of user name -> {role, salt, hash, scrypt}")
        for name, u in users.items():
            for key in ("role", "salt", "hash", "scrypt"):
                if not isinstance(u, dict) or key not in u:
                    raise ConfigError(src, f"users.{name}.{key}", "missing")
            if u["role"] not in ROLES:
                raise ConfigError(src, f"users.{name}.role", f"{u['role']!r} is not one of {', '.join(ROLES)}")
        return users

    def __len__(self) -> int:
        return len(self._users)

    def names(self) -> list[str]:
        return sorted(self._users)

    def add(self, name: str, role: str, password: str) -> None:
        """Add or replace ``name`` and write the file (mode 0600)."""
        if not name or not name.replace("_", "").replace("-", "").replace(".", "").isalnum():
            raise ValueError(f"user name {name!r}: use letters, digits, '.', '-' and '_'")
        if role not in ROLES:
            raise ValueError(f"--role: {role!r} is not one of {', '.join(ROLES)}")
        if len(password) < 8:
            raise ValueError("password: at least 8 characters")
        salt = secrets.token_bytes(16)
        self._users[name] = {"role": role, "salt": salt.hex(), "hash": _hash(password, salt, SCRYPT).hex(),
                             "scrypt": dict(SCRYPT)}
        self._write()

    def _write(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(self.path.suffix + ".tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump({"users": self._users}, fh, indent=1, sort_keys=True)
            fh.write("\n")
        os.replace(tmp, self.path)

    def check(self, name: str, password: str) -> User | None:
        """The user, if ``password`` is theirs; else None (same work either way)."""
        u = self._users.get(name)
        if u is None:
            _hash(password, _DUMMY_SALT, SCRYPT)
            return None
        ok = hmac.compare_digest(_hash(password, bytes.fromhex(u["salt"]), u["scrypt"]), bytes.fromhex(u["hash"]))
        return User(name, u["role"]) if ok else None


def first_start(users: Users) -> str | None:
    """No users yet: create ``engineer`` (role engineer) with a random password and return
    it (to be shown once); else None."""
    if len(users):
        return None
    password = secrets.token_urlsafe(12)
    users.add("engineer", "engineer", password)
    return password
