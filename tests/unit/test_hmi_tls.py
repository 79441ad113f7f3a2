"""``viper hmi --tls-cert PEM --tls-key PEM``: the page over HTTPS (uvicorn's TLS), with a
self-signed certificate made here; the session cookie is Secure; plain HTTP to the port gets
nothing; a certificate that is missing, alone, or not the key's is refused before anything
starts (exit 2)."""
from __future__ import annotations

import datetime
import ipaddress
import ssl
import threading
import time

import httpx
import pytest
import uvicorn
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from controller.cli.defaults import cell_path
from controller.cli.hmi import check_tls, server_config
from controller.cli.main import main
from controller.hmi.app import create_app
from controller.hmi.audit import AuditLog
from controller.hmi.station import Station
from controller.hmi.users import Users
from pg_cluster import _free_port

ENG = ("erik", "engineer-pw-1")


def _pair(folder, name: str):
    """A self-signed certificate for 127.0.0.1 and its key, as PEM files."""
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "viper-hmi-test")])
    now = datetime.datetime.now(datetime.timezone.utc)
    cert = (x509.CertificateBuilder().subject_name(subject).issuer_name(subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=1))
            .not_valid_after(now + datetime.timedelta(days=1))
            .add_extension(x509.SubjectAlternativeName([x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]),
                           critical=False)
            .sign(key, hashes.SHA256()))
    c, k = folder / f"{name}.crt", folder / f"{name}.key"
    c.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    k.write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                    serialization.NoEncryption()))
    return str(c), str(k)


def test_a_bad_pair_is_refused_before_anything_starts(tmp_path, capsys):
    cert, key = _pair(tmp_path, "a")
    _, other_key = _pair(tmp_path, "b")
    assert check_tls(None, None) is None and check_tls(cert, key) is None
    assert "go together" in check_tls(cert, None)
    assert "no such file" in check_tls(cert, str(tmp_path / "none.key"))
    assert "not a certificate and its private key" in check_tls(cert, other_key)
    assert "not a certificate" in check_tls(key, key)
    db = tmp_path / "r" / "viper.db"
    assert main(["hmi", "--db", str(db), "--tls-cert", cert, "--tls-key", other_key]) == 2
    err = capsys.readouterr().err
    assert "--tls-cert" in err and "Traceback" not in err
    assert not db.exists() and not (tmp_path / "r" / "hmi_users.json").exists()     # nothing started


@pytest.mark.timeout(120)
def test_the_page_over_https_with_a_secure_cookie(tmp_path):
    cert, key = _pair(tmp_path, "a")
    users = Users(tmp_path / "users.json")
    users.add(ENG[0], "engineer", ENG[1])
    station = Station(cell_path(None), str(tmp_path / "viper.db"))
    station.start()
    app = create_app(station, users, AuditLog(tmp_path / "audit.jsonl"), tmp_path, https=True)
    port = _free_port()
    server = uvicorn.Server(server_config(app, "127.0.0.1", port, cert, key))
    thread = threading.Thread(target=server.run, name="hmi-tls", daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 20
        while not server.started:
            assert time.monotonic() < deadline and thread.is_alive(), "uvicorn did not start"
            time.sleep(0.05)
        trust = ssl.create_default_context(cafile=cert)          # the self-signed certificate is the authority
        with httpx.Client(base_url=f"https://127.0.0.1:{port}", verify=trust, timeout=10) as c:
            assert c.get("/").status_code == 200
            assert c.get("/api/state").status_code == 401
            r = c.post("/api/login", json={"user": ENG[0], "password": ENG[1]})
            assert r.status_code == 200
            cookie = r.headers["set-cookie"].lower()
            assert "viper_hmi=" in cookie and "secure" in cookie and "httponly" in cookie
            assert c.get("/api/state").json()["state"] == "Stopped"
        with pytest.raises(httpx.HTTPError):                    # not trusted without the certificate
            httpx.get(f"https://127.0.0.1:{port}/", timeout=10)
        with pytest.raises(httpx.HTTPError):                    # plain HTTP: no page
            httpx.get(f"http://127.0.0.1:{port}/", timeout=10)
    finally:
        server.should_exit = True
        thread.join(20)
        app.state.parts_reader.close()
        station.close()
