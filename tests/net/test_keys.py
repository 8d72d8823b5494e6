"""`telearm keys`: a CA and two station certificates that verify, with private keys kept private."""

from __future__ import annotations

import ipaddress
import stat
from pathlib import Path

import pytest

pytest.importorskip("cryptography", reason="the [net] extra brings cryptography")

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from telearm.cli import main
from telearm.net.keys import make_keys, make_station, station_files


def _cert(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_station_certificates_are_signed_by_the_ca_and_name_their_role(tmp_path: Path) -> None:
    make_keys(tmp_path, robot_hosts=["robot.local", "192.0.2.7"])
    ca = _cert(tmp_path / "ca.pem")
    for role in ("operator", "robot"):
        files = station_files(tmp_path, role)
        cert = _cert(files.certificate)
        cert.verify_directly_issued_by(ca)
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == role
        eku = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert ExtendedKeyUsageOID.SERVER_AUTH in eku and ExtendedKeyUsageOID.CLIENT_AUTH in eku
        assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
        assert stat.S_IMODE(files.private_key.stat().st_mode) == 0o600
    assert stat.S_IMODE((tmp_path / "ca-key.pem").stat().st_mode) == 0o600
    san = _cert(tmp_path / "robot.pem").extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "robot.local" in san.get_values_for_type(x509.DNSName)
    assert ipaddress.ip_address("192.0.2.7") in san.get_values_for_type(x509.IPAddress)
    assert ipaddress.ip_address("127.0.0.1") in san.get_values_for_type(x509.IPAddress)


def test_a_certificate_from_another_ca_does_not_verify(tmp_path: Path) -> None:
    make_keys(tmp_path / "a")
    make_keys(tmp_path / "b")
    with pytest.raises(InvalidSignature):  # same CA name, another key
        _cert(tmp_path / "b" / "operator.pem").verify_directly_issued_by(_cert(tmp_path / "a" / "ca.pem"))


def test_a_station_certificate_needs_a_ca(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no CA here"):
        make_station(tmp_path, "robot")
    with pytest.raises(ValueError, match="role"):
        make_station(tmp_path, "router")


def test_the_command_refuses_to_replace_a_ca_unless_forced(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["keys", "--out", str(tmp_path)]) == 0
    first = (tmp_path / "ca.pem").read_bytes()
    assert main(["keys", "--out", str(tmp_path)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["keys", "--out", str(tmp_path), "--role", "robot", "--robot-host", "robot.lan"]) == 0
    assert (tmp_path / "ca.pem").read_bytes() == first  # a new robot certificate, same CA
    assert isinstance(
        x509.load_pem_x509_certificate((tmp_path / "robot.pem").read_bytes()).public_key(),
        ec.EllipticCurvePublicKey,
    )
