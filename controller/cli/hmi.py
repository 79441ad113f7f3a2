"""``viper hmi``: the operator's station in a browser (controller/hmi/, docs/hmi.md).

Serves the run screen on http://HOST:PORT (loopback by default) until Ctrl-C / SIGTERM,
which stops a run in progress as ``viper run``'s first signal does (the part in progress is
rejected STOPPED_OPERATOR and reported), then closes the devices and the store.
``--add-user NAME --role ROLE`` adds a user to the users file and exits (the password is
read from the terminal, or from the first line of stdin when it is not a terminal).
"""
from __future__ import annotations

import getpass
import sys
from pathlib import Path

from controller.cli.defaults import DEFAULT_CELL, cell_path


def register(subparsers) -> None:
    p = subparsers.add_parser("hmi", help="the operator's station: run screen in a browser (default: the "
                                          "simulated cell, http://127.0.0.1:8080)")
    p.add_argument("--cell", default=None, help=f"cell config (default {DEFAULT_CELL})")
    p.add_argument("--db", default="results/viper.db",
                   help="results store: a SQLite file or postgresql://... (default results/viper.db)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1: this host only)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    p.add_argument("--config", default=None, help="folder of recipes/ and plans/ to choose from (default config)")
    p.add_argument("--users", default=None, help="users file (default: hmi_users.json beside the database)")
    p.add_argument("--audit", default=None, help="audit log (default: hmi_audit.jsonl beside the database)")
    p.add_argument("--images", choices=("all", "failures", "none"), default="failures",
                   help="which images to keep (default: failures)")
    p.add_argument("--opcua", metavar="URL", default=None,
                   help="also serve the station over OPC UA for the line, e.g. opc.tcp://127.0.0.1:4840 "
                        "(docs/opcua.md; anonymous on loopback only, else the users file's users)")
    p.add_argument("--opcua-pki", metavar="DIR", default=None,
                   help="OPC UA certificate folder (own/, trusted/, rejected/): encrypted channels; default "
                        "for a non-loopback endpoint: opcua_pki/ beside the users file (docs/opcua.md)")
    p.add_argument("--tls-cert", metavar="PEM", default=None,
                   help="serve HTTPS with this certificate (chain) file; needs --tls-key")
    p.add_argument("--tls-key", metavar="PEM", default=None, help="the private key of --tls-cert (unencrypted PEM)")
    p.add_argument("--add-user", metavar="NAME", help="add (or replace) a user in the users file, then exit")
    p.add_argument("--role", choices=("operator", "engineer"), default="operator",
                   help="the role of --add-user (default operator)")
    p.set_defaults(func=run)


def _config_dir(arg: str | None) -> Path:
    if arg:
        return Path(arg)
    here = Path("config")
    return here if here.is_dir() else Path(__file__).resolve().parents[2] / "config"


def _add_user(users, name: str, role: str) -> int:
    if sys.stdin.isatty():
        pw = getpass.getpass(f"password for {name}: ")
        if getpass.getpass("again: ") != pw:
            raise ValueError("password: the two entries differ")
    else:
        pw = sys.stdin.readline().rstrip("\n")
    users.add(name, role, pw)
    print(f"{users.path}: user {name!r} (role {role}) written")
    return 0


def run(args) -> int:
    from controller.hmi.audit import AuditLog
    from controller.hmi.users import Users, first_start

    from controller.store.backends import SqliteBackend, StoreOpenError, backend_for

    try:                                 # --db as the store reads it (a path, sqlite:///PATH, postgresql://...)
        backend = backend_for(args.db, timeout_s=1.0, cell=None)
    except StoreOpenError as exc:
        print(f"viper: --db {exc}", file=sys.stderr)
        return 2
    if isinstance(backend, SqliteBackend):
        args.db = str(backend.path)
    db_dir = backend.path.parent if isinstance(backend, SqliteBackend) else Path("results")   # as viper run
    users = Users(args.users or db_dir / "hmi_users.json")
    if args.add_user:
        return _add_user(users, args.add_user, args.role)
    if not (0 < args.port < 65536):
        raise ValueError(f"--port: {args.port} is not a TCP port")
    problem = check_tls(args.tls_cert, args.tls_key)
    if problem:
        print(f"viper: {problem}", file=sys.stderr)
        return 2
    password = first_start(users)
    if password is not None:
        print(f"viper hmi: created {users.path} with user 'engineer' (role engineer), password: {password}\n"
              f"  (shown this once; add users with `viper hmi --add-user NAME --role operator|engineer`)",
              file=sys.stderr, flush=True)
    return serve(args, users, AuditLog(args.audit or db_dir / "hmi_audit.jsonl"))


def check_tls(cert: str | None, key: str | None) -> str | None:
    """None when the pair can serve TLS (or neither is given), else what is wrong with it."""
    import ssl

    if cert is None and key is None:
        return None
    if cert is None or key is None:
        return "--tls-cert and --tls-key go together (the certificate and its private key)"
    for opt, path in (("--tls-cert", cert), ("--tls-key", key)):
        if not Path(path).is_file():
            return f"{opt} {path}: no such file"
    try:
        ssl.create_default_context(ssl.Purpose.CLIENT_AUTH).load_cert_chain(cert, key)
    except (ssl.SSLError, OSError, ValueError) as e:
        return f"--tls-cert {cert} / --tls-key {key}: not a certificate and its private key ({e})"
    return None


def server_config(app, host: str, port: int, cert: str | None = None, key: str | None = None):
    """The uvicorn server of the page (HTTPS when ``cert`` and ``key`` are given)."""
    import uvicorn

    return uvicorn.Config(app, host=host, port=port, log_level="warning", ws="websockets-sansio",
                          ssl_certfile=cert if cert and key else None, ssl_keyfile=key if cert and key else None)


def serve(args, users, audit) -> int:
    import uvicorn

    from controller.hmi.app import create_app
    from controller.hmi.station import Refused, Station
    from controller.store import StoreOpenError
    from controller.store.backends import redact

    station = Station(cell_path(args.cell), args.db, image_policy=args.images)
    try:
        station.start()
    except Refused as e:
        print(f"viper: {e.message}", file=sys.stderr)
        return 1
    except StoreOpenError as e:        # unreachable server, bad credentials, newer schema: nothing started
        print(f"viper: --db {e}", file=sys.stderr)
        return 2
    opcua = None
    try:
        if args.opcua:
            opcua = _start_opcua(args, station, users, audit)
            if opcua is None:
                return 1
        tls = args.tls_cert is not None
        app = create_app(station, users, audit, _config_dir(args.config), https=tls)
        where = f"{'https' if tls else 'http'}://{args.host}:{args.port}/"
        print(f"viper hmi: {station.cell_cfg.name} cell, results -> {redact(args.db)}, audit -> {audit.path}; "
              f"serving {where} (Ctrl-C to end)", file=sys.stderr, flush=True)
        if args.host not in ("127.0.0.1", "localhost", "::1") and not tls:
            print(f"viper hmi: warning: serving on {args.host}: other hosts can reach the login page (plain HTTP)",
                  file=sys.stderr, flush=True)
        uvicorn.Server(server_config(app, args.host, args.port, args.tls_cert, args.tls_key)).run()
        app.state.parts_reader.close()
    finally:
        if station.running:
            print("viper hmi: ending: the run in progress is stopped (the part in progress rejected "
                  "STOPPED_OPERATOR and reported)", file=sys.stderr, flush=True)
        if opcua is not None:
            opcua.stop()
        station.close()
    return 0


def _start_opcua(args, station, users, audit):
    """The OPC UA server on the same station (None: refused, the reason printed)."""
    from controller.opcua.pki import station_pki
    from controller.opcua.security import OpcuaRefused, parse_endpoint
    from controller.opcua.server import OpcuaServer
    from drivers.errors import ConfigError

    try:
        pki = station_pki(args.opcua_pki, parse_endpoint(args.opcua).loopback, users.path)
        server = OpcuaServer(station, args.opcua, users=users, audit=audit, config_dir=_config_dir(args.config),
                             pki=pki)
        server.start()
    except (OpcuaRefused, ConfigError, OSError) as e:
        print(f"viper: {e if isinstance(e, ConfigError) else f'--opcua: {e}'}", file=sys.stderr)
        return None
    who = "anonymous (loopback) or users" if server.endpoint.loopback else f"users of {users.path} only"
    print(f"viper hmi: OPC UA on {server.url} (namespace urn:viper:station; {who}; {server.security_text()})",
          file=sys.stderr, flush=True)
    return server
