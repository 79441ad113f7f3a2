"""The OPC UA server's certificates: its own, and the client certificates it trusts.

A station folder (``--opcua-pki DIR``; default ``opcua_pki/`` beside the users file) laid out
as OPC UA servers commonly keep it (OPC 10000-12 section 7: a trust list per application):

- ``own/cert.der``, ``own/key.pem``: the server's application instance certificate and key.
  Made on first start (RSA 2048, self-signed, valid one year, the application URI
  ``urn:viper:station`` and the endpoint's host in its subject alternative names) with asyncua's
  own helper when the folder has none; replace them with a plant CA's certificate to taste.
- ``trusted/``: client certificates (DER or PEM, any file name) that may open an encrypted
  channel. Nothing else may: a client whose certificate is not here is refused
  (BadCertificateUntrusted) and its certificate is written to ``rejected/`` under its SHA-256
  thumbprint, so an administrator trusts it by moving that file to ``trusted/``. The folder is
  read at each session, so trusting needs no restart.
- A trusted certificate outside its validity period is refused BadCertificateTimeInvalid.

The policies offered (:func:`policies`): on a loopback endpoint SecurityPolicy None and the
encrypting ones; on any other host only the encrypting ones (Basic256Sha256 and
Aes256Sha256RsaPss, SignAndEncrypt), so a user's password never crosses the network in clear.
"""
from __future__ import annotations

import hashlib
from datetime import datetime, timezone
from pathlib import Path

from asyncua import ua
from asyncua.common.utils import ServiceError
from asyncua.crypto.cert_gen import setup_self_signed_certificate
from cryptography import x509
from cryptography.hazmat.primitives.serialization import Encoding
from cryptography.x509.oid import ExtendedKeyUsageOID

ENCRYPTED = [ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt,
             ua.SecurityPolicyType.Aes256Sha256RsaPss_SignAndEncrypt]
PLAIN = [ua.SecurityPolicyType.NoSecurity]


def policies(loopback: bool) -> list[ua.SecurityPolicyType]:
    """The security policies an endpoint offers: None on loopback only, else encrypted only."""
    return (PLAIN + ENCRYPTED) if loopback else list(ENCRYPTED)


def thumbprint(cert: x509.Certificate) -> str:
    """SHA-256 of the certificate's DER bytes, hex (the name under which rejected/ keeps it)."""
    return hashlib.sha256(cert.public_bytes(Encoding.DER)).hexdigest()


class Pki:
    """The station's certificate folder (see the module's docstring)."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.cert_file = self.folder / "own" / "cert.der"
        self.key_file = self.folder / "own" / "key.pem"
        self.trusted = self.folder / "trusted"
        self.rejected = self.folder / "rejected"

    async def own(self, app_uri: str, host: str) -> tuple[Path, Path]:
        """The server's certificate and key files, made (self-signed) when missing or invalid."""
        for d in (self.cert_file.parent, self.trusted, self.rejected):
            d.mkdir(parents=True, exist_ok=True)
        await setup_self_signed_certificate(
            self.key_file, self.cert_file, app_uri, host, [ExtendedKeyUsageOID.SERVER_AUTH],
            {"countryName": "DE", "organizationName": "viper", "commonName": f"viper station {host}"})
        self.key_file.chmod(0o600)
        return self.cert_file, self.key_file

    def trusted_thumbprints(self) -> set[str]:
        """The thumbprints of trusted/'s certificates (files that are not certificates are skipped)."""
        found = set()
        for f in sorted(self.trusted.glob("*")) if self.trusted.is_dir() else []:
            cert = _read_cert(f)
            if cert is not None:
                found.add(thumbprint(cert))
        return found

    async def validate(self, cert: x509.Certificate, app_description: ua.ApplicationDescription) -> None:
        """asyncua's certificate validator hook: trusted and in date, or a ServiceError."""
        tp = thumbprint(cert)
        if tp not in self.trusted_thumbprints():
            self.rejected.mkdir(parents=True, exist_ok=True)
            (self.rejected / f"{tp}.der").write_bytes(cert.public_bytes(Encoding.DER))
            raise ServiceError(ua.StatusCodes.BadCertificateUntrusted)
        now = datetime.now(timezone.utc)
        if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
            raise ServiceError(ua.StatusCodes.BadCertificateTimeInvalid)


def _read_cert(path: Path) -> x509.Certificate | None:
    if not path.is_file():
        return None
    data = path.read_bytes()
    try:
        return x509.load_pem_x509_certificate(data) if b"-----BEGIN" in data else x509.load_der_x509_certificate(data)
    except ValueError:
        return None


async def load_into(server, pki: Pki, app_uri: str, host: str) -> None:
    """Give an asyncua Server its certificate, key and the trust-list validator."""
    cert_file, key_file = await pki.own(app_uri, host)
    await server.load_certificate(str(cert_file))
    await server.load_private_key(str(key_file))
    server.set_certificate_validator(pki.validate)


def station_pki(arg: str | None, loopback: bool, users_file: str | Path | None) -> Pki | None:
    """The certificate folder a command line gives: ``--opcua-pki DIR`` when given; else, for a
    non-loopback endpoint, ``opcua_pki/`` beside the users file (such an endpoint always encrypts);
    else None (a loopback endpoint serves SecurityPolicy None only, and writes no keys)."""
    if arg:
        return Pki(arg)
    if loopback or users_file is None:
        return None
    return Pki(Path(users_file).parent / "opcua_pki")
