"""The stations' keys: a private certificate authority and one certificate per station, for mutual TLS.

Both stations trust only this CA, so a peer without a certificate it signed cannot even finish the TLS
handshake (Zenoh's ``enable_mtls``). Every certificate names its station in its common name (``operator``
or ``robot``) and carries both serverAuth and clientAuth, because either station may listen or connect;
its subject alternative names are the names and addresses the other station dials (checked on connect).
The keys are ECDSA P-256 made by the ``cryptography`` library; nothing here is home-made cryptography.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

#: The station roles a certificate can be made for; the common name of its certificate.
ROLES = ("operator", "robot")
#: Names every certificate is valid for, besides the ones the user adds: this machine over loopback.
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")


@dataclass(frozen=True)
class StationFiles:
    """Where one station's credentials live inside a key folder."""

    ca: Path
    certificate: Path
    private_key: Path


def station_files(folder: str | Path, role: str) -> StationFiles:
    """The three files a station needs (its own certificate and key, and the CA's certificate)."""
    d = Path(folder)
    return StationFiles(d / "ca.pem", d / f"{role}.pem", d / f"{role}-key.pem")


def _write(path: Path, data: bytes, secret: bool) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if secret:  # created 0600 from the start, never world-readable for a moment
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
    else:
        path.write_bytes(data)


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )


def _subject_alt_names(names: Iterable[str]) -> x509.SubjectAlternativeName:
    entries: list[x509.GeneralName] = []
    for name in dict.fromkeys(names):
        try:
            entries.append(x509.IPAddress(ipaddress.ip_address(name)))
        except ValueError:
            entries.append(x509.DNSName(name))
    return x509.SubjectAlternativeName(entries)


def make_ca(folder: str | Path, name: str = "telearm CA", days: int = 3650) -> tuple[Path, Path]:
    """A new CA in ``folder``: ``ca.pem`` (give it to both stations) and ``ca-key.pem`` (keep it offline)."""
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    now = dt.datetime.now(dt.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=False,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    d = Path(folder)
    _write(d / "ca.pem", cert.public_bytes(serialization.Encoding.PEM), secret=False)
    _write(d / "ca-key.pem", _key_pem(key), secret=True)
    return d / "ca.pem", d / "ca-key.pem"


def make_station(
    folder: str | Path, role: str, hosts: Iterable[str] = (), days: int = 825, ca_folder: str | Path | None = None
) -> StationFiles:
    """A certificate for ``role`` signed by the CA in ``ca_folder`` (default: ``folder``).

    ``hosts`` are the names and addresses other stations use to reach this one (``robot.local``,
    ``192.0.2.7``); loopback names are always included. The name is checked on connect.
    """
    if role not in ROLES:
        raise ValueError(f"a station role is one of {', '.join(ROLES)}, got {role!r}")
    src = Path(ca_folder) if ca_folder is not None else Path(folder)
    try:
        ca_cert = x509.load_pem_x509_certificate((src / "ca.pem").read_bytes())
        ca_key = serialization.load_pem_private_key((src / "ca-key.pem").read_bytes(), password=None)
    except FileNotFoundError as e:
        raise FileNotFoundError(f"{e.filename}: no CA here; make one first (telearm keys --out {src})") from None
    if not isinstance(ca_key, ec.EllipticCurvePrivateKey):
        raise ValueError(f"{src / 'ca-key.pem'}: expected an EC private key")
    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, role)]))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=True,
                key_cert_sign=False,
                crl_sign=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(
            x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
            critical=False,
        )
        .add_extension(_subject_alt_names([*LOOPBACK_NAMES, *hosts]), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    files = station_files(folder, role)
    if ca_folder is not None:
        _write(files.ca, (src / "ca.pem").read_bytes(), secret=False)
    _write(files.certificate, cert.public_bytes(serialization.Encoding.PEM), secret=False)
    _write(files.private_key, _key_pem(key), secret=True)
    return files


def make_keys(
    folder: str | Path, operator_hosts: Iterable[str] = (), robot_hosts: Iterable[str] = ()
) -> list[Path]:
    """A CA and both stations' certificates in ``folder`` (what ``telearm keys`` does); the files written."""
    ca, ca_key = make_ca(folder)
    op = make_station(folder, "operator", operator_hosts)
    rb = make_station(folder, "robot", robot_hosts)
    return [ca, ca_key, op.certificate, op.private_key, rb.certificate, rb.private_key]
