"""Who may use the OPC UA server.

- The endpoint's host is loopback (127.0.0.0/8, ::1, localhost): anonymous sessions are
  accepted (only processes of this host can connect), and so are the users of the users file.
- Any other host: anonymous sessions are refused; the server refuses to start at all unless the
  users file (controller/hmi/users.py: scrypt hashes, the same file as ``viper hmi``'s page)
  holds at least one user. A client logs in with the user's name and password.

Roles, as on the page: an ``operator`` (and an anonymous loopback session) may call the PackML
command methods; selecting the recipe needs an ``engineer``. The caller of a method is known
through asyncua's permission ruleset hook, which runs in the request's task just before the
request is served: :class:`StationRuleset` notes the session's user in :data:`CALLER`.

Channels (controller/opcua/pki.py): with a certificate folder, a loopback endpoint offers
SecurityPolicy None and the encrypting policies, any other endpoint the encrypting policies only
(a client must present a certificate from the folder's trusted/); without one, SecurityPolicy
None only, and a non-loopback endpoint is refused (a password would cross the network in clear).
"""
from __future__ import annotations

import contextvars
import ipaddress
from dataclasses import dataclass
from urllib.parse import urlsplit

from asyncua.crypto.permission_rules import SimpleRoleRuleset, User, UserRole
from asyncua.server.user_managers import UserManager

from common.errors import ConfigError

ANONYMOUS = "anonymous"
CALLER: contextvars.ContextVar[User | None] = contextvars.ContextVar("viper_opcua_caller", default=None)


class OpcuaRefused(Exception):
    """The server cannot start as asked (the message says why and what to do)."""


@dataclass(frozen=True)
class Endpoint:
    url: str
    host: str
    port: int
    loopback: bool


def parse_endpoint(url: str) -> Endpoint:
    """``opc.tcp://HOST:PORT[/path]`` -> :class:`Endpoint`; ConfigError("--opcua", ...) otherwise."""
    parts = urlsplit(url)
    if parts.scheme != "opc.tcp" or not parts.hostname:
        raise ConfigError("--opcua", "url", f"{url!r}: expected opc.tcp://HOST:PORT (e.g. opc.tcp://127.0.0.1:4840)")
    try:
        port = parts.port or 4840
    except ValueError:
        raise ConfigError("--opcua", "url", f"{url!r}: the port is not a number 1..65535") from None
    if not 0 < port < 65536:
        raise ConfigError("--opcua", "url", f"{url!r}: the port is not a number 1..65535")
    return Endpoint(url, parts.hostname, port, is_loopback(parts.hostname))


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False          # a name: it may resolve to anything


def check_access(endpoint: Endpoint, users, pki=None) -> None:
    """Refuse a non-loopback endpoint without users, or without certificates to encrypt its
    channels (:class:`OpcuaRefused`)."""
    if endpoint.loopback:
        return
    if users is None or len(users) == 0:
        raise OpcuaRefused(f"{endpoint.url}: not a loopback address, and no users are configured: refused "
                           f"(anonymous access is served on loopback only; add users with "
                           f"`viper hmi --add-user NAME --role operator|engineer`)")
    if pki is None:
        raise OpcuaRefused(f"{endpoint.url}: not a loopback address, and no certificate folder (--opcua-pki) "
                           f"to encrypt its channels: refused (passwords would cross the network in clear)")


class StationUsers(UserManager):
    """asyncua's user manager on the station's users file (may be None: anonymous loopback only)."""

    def __init__(self, users, loopback: bool):
        self.users, self.loopback = users, loopback
        self._roles: dict[str, str] = {}          # user name -> role, as of the last login

    def get_user(self, iserver, username=None, password=None, certificate=None) -> User | None:
        """asyncua calls this at ActivateSession; ``certificate`` is the secure channel's client
        certificate (empty on a SecurityPolicy None channel). Off loopback a session on a channel
        without one is refused even with a good password: asyncua itself serves a None channel
        (for discovery) whatever policies are offered, and would activate a session over it."""
        if not self.loopback and not certificate:          # None or b"" (asyncua: a None channel)
            return None
        if username is None:
            return User(role=UserRole.User, name=ANONYMOUS) if self.loopback else None
        if self.users is None or password is None:
            return None
        u = self.users.check(username, password)
        if u is None:
            return None
        self._roles[u.name] = u.role
        return User(role=UserRole.User, name=u.name)

    def role(self, user: User | None) -> str | None:
        """The caller's station role: operator / engineer; an anonymous loopback session is an operator."""
        if user is None or user.name is None:
            return None
        if user.name == ANONYMOUS:
            return "operator" if self.loopback else None
        return self._roles.get(user.name)


class StationRuleset(SimpleRoleRuleset):
    """asyncua's own role table (users read, browse, subscribe and call; nobody edits the address
    space), noting each request's user for the method handlers."""

    def check_validity(self, user, action_type_id, body):
        CALLER.set(user if isinstance(user, User) else None)
        return super().check_validity(user, action_type_id, body)
