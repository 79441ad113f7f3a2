"""The OPC UA server's secured channels, with asyncua's client against a real server: an encrypted
channel needs a trusted client certificate, and a non-loopback endpoint needs a user and an
encrypted channel (split from test_opcua.py, whose station and helpers it shares)."""
from __future__ import annotations

import asyncio
import socket
from pathlib import Path

import pytest
from asyncua import Client, ua

from controller.hmi.users import Users
from controller.opcua.pki import Pki
from controller.opcua.security import is_loopback
from test_opcua import NS, OP, WATCHDOG_S, Station_, call_raw, free_port


def _own_address() -> str | None:
    """A non-loopback address of this host (the one a UDP socket would leave by), if any."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("198.51.100.1", 9))                     # TEST-NET-2: nothing is sent
            addr = s.getsockname()[0]
    except OSError:
        return None
    return None if is_loopback(addr) else addr


CLIENT_URI = "urn:viper:test-client"


def client_cert(folder: Path) -> tuple[Path, Path]:
    """A self-signed client application certificate (asyncua's helper), DER + PEM key."""
    from asyncua.crypto.cert_gen import setup_self_signed_certificate
    from cryptography.x509.oid import ExtendedKeyUsageOID

    folder.mkdir(parents=True, exist_ok=True)
    cert, key = folder / "client.der", folder / "client.pem"
    asyncio.run(setup_self_signed_certificate(key, cert, CLIENT_URI, "localhost", [ExtendedKeyUsageOID.CLIENT_AUTH],
                                              {"commonName": "viper test client"}))
    return cert, key


async def encrypted_client(url: str, cert: Path, key: Path, user: tuple[str, str] | None = None) -> Client:
    c = Client(url, timeout=10, watchdog_intervall=WATCHDOG_S)
    c.application_uri = CLIENT_URI
    await c.set_security_string(f"Basic256Sha256,SignAndEncrypt,{cert},{key}")
    if user is not None:
        c.set_user(user[0])
        c.set_password(user[1])
    return c


async def activate_in_clear(url: str, user: str, password: str) -> str:
    """A client that skips the endpoint check: a SecurityPolicy None channel (asyncua serves one for
    discovery whatever is offered), a session, and a user name + password in clear. The server's
    answer to ActivateSession, by name ("activated" if it took it)."""
    c = Client(url, timeout=10, watchdog_intervall=WATCHDOG_S)
    await c.connect_socket()
    try:
        await c.send_hello()
        await c.open_secure_channel()
        await c.uaclient.create_session(ua.CreateSessionParameters(
            ClientDescription=ua.ApplicationDescription(ApplicationUri=CLIENT_URI), EndpointUrl=url,
            SessionName="in clear", RequestedSessionTimeout=10000, ClientNonce=b"0" * 32))
        token = ua.UserNameIdentityToken(UserName=user, Password=password.encode(), PolicyId="username")
        try:
            await c.uaclient.activate_session(ua.ActivateSessionParameters(UserIdentityToken=token))
        except ua.UaStatusCodeError as e:
            return type(e).__name__
        return "activated"
    finally:
        c.disconnect_socket()


def test_encrypted_channel_needs_a_trusted_client_certificate(tmp_path):
    """Loopback with a certificate folder: None still served; an encrypted channel from an
    untrusted client refused, its certificate written to rejected/; moved to trusted/, the same
    client connects (no restart) and reads the state over Basic256Sha256 SignAndEncrypt."""
    pki = Pki(tmp_path / "pki")
    cert, key = client_cert(tmp_path / "client")
    with Station_(tmp_path, pki=pki) as st:
        assert (pki.cert_file.is_file() and pki.key_file.is_file() and pki.key_file.stat().st_mode & 0o077 == 0)

        async def go():
            async with Client(st.url, timeout=10, watchdog_intervall=WATCHDOG_S) as c:                  # loopback: SecurityPolicy None too
                eps = await c.get_endpoints()
            modes = {(e.SecurityPolicyUri.rsplit("#", 1)[-1], e.SecurityMode) for e in eps}
            assert ("None", ua.MessageSecurityMode.None_) in modes
            assert ("Basic256Sha256", ua.MessageSecurityMode.SignAndEncrypt) in modes
            with pytest.raises(Exception) as refused:
                async with await encrypted_client(st.url, cert, key):
                    pass
            assert "BadCertificateUntrusted" in repr(refused.value) or isinstance(refused.value, ua.UaError)
            rejected = list(pki.rejected.glob("*.der"))
            assert len(rejected) == 1 and rejected[0].read_bytes() == cert.read_bytes()
            rejected[0].rename(pki.trusted / rejected[0].name)           # the administrator trusts it
            async with await encrypted_client(st.url, cert, key) as c:
                idx = await c.get_namespace_index(NS)
                r = await call_raw(c, idx, "VisionStateMachine", "Hold")        # served, and refused by state
                assert r.StatusCode.value == ua.StatusCodes.BadInvalidState
        asyncio.run(asyncio.wait_for(go(), 90))


def test_non_loopback_endpoint_needs_a_user_and_an_encrypted_channel(tmp_path):
    addr = _own_address()
    if addr is None:
        pytest.skip("this host has no non-loopback address")
    users = Users(tmp_path / "users.json")
    users.add(OP[0], "operator", OP[1])
    pki = Pki(tmp_path / "pki")
    cert, key = client_cert(tmp_path / "client")
    pki.trusted.mkdir(parents=True)
    (pki.trusted / "client.der").write_bytes(cert.read_bytes())
    st = Station_(tmp_path, users, pki)
    st.url = f"opc.tcp://{addr}:{free_port()}"
    with st:
        async def go():
            eps = await Client(st.url, timeout=10, watchdog_intervall=WATCHDOG_S).connect_and_get_server_endpoints()   # discovery
            assert {e.SecurityMode for e in eps} == {ua.MessageSecurityMode.SignAndEncrypt}
            with pytest.raises(ua.UaError):                           # a user in clear: asyncua's client
                c = Client(st.url, timeout=10, watchdog_intervall=WATCHDOG_S)                        # finds no such endpoint ...
                c.set_user(OP[0])
                c.set_password(OP[1])
                async with c:
                    pass
            assert await activate_in_clear(st.url, *OP) == "BadUserAccessDenied"   # ... nor does the server take one
            with pytest.raises(ua.UaError):                           # encrypted, but anonymous
                async with await encrypted_client(st.url, cert, key):
                    pass
            async with await encrypted_client(st.url, cert, key, OP) as c:
                idx = await c.get_namespace_index(NS)
                r = await call_raw(c, idx, "VisionStateMachine", "Hold")
                assert r.StatusCode.value == ua.StatusCodes.BadInvalidState
                assert r.OutputArguments[0].Value.startswith("command Hold refused in state Stopped")
                r = await call_raw(c, idx, "RecipeManagement", "SelectRecipe", "stepped_block", "")
                assert r.StatusCode.value == ua.StatusCodes.BadUserAccessDenied   # an operator does not select
        asyncio.run(asyncio.wait_for(go(), 90))
