"""A deployment's certificate authority and certificates for zenoh's TLS links (mutual TLS:
both ends show a certificate the deployment's CA signed), made with ``cryptography``.

``write_tls(folder, subjects, routers)``: ``ca.pem`` (and its key, which never leaves the run
folder), one certificate per router (``<router>.pem``, valid for the names and addresses it is
reached at) and per client subject (``<subject>.pem``); each certificate's common name is its
owner's name, so the routers' access rules can match it. Keys are written 0600. ``tls_link``
is the ``transport/link/tls`` config of one end.
"""

from __future__ import annotations

import datetime
import ipaddress
from pathlib import Path

from shared.security import write_private

VALID_DAYS = 365


def _key():
    from cryptography.hazmat.primitives.asymmetric import ec

    return ec.generate_private_key(ec.SECP256R1())


def _name(cn: str):
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    return x509.Name(
        [
            x509.NameAttribute(NameOID.ORGANIZATION_NAME, "liftnav deployment"),
            x509.NameAttribute(NameOID.COMMON_NAME, cn),
        ]
    )


def _pem(cert) -> bytes:
    from cryptography.hazmat.primitives import serialization

    return cert.public_bytes(serialization.Encoding.PEM)


def _key_pem(key) -> str:
    from cryptography.hazmat.primitives import serialization

    return key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    ).decode()


def _builder(subject: str, issuer, public_key, days: int, now: datetime.datetime):
    from cryptography import x509

    return (
        x509.CertificateBuilder()
        .subject_name(_name(subject))
        .issuer_name(issuer)
        .public_key(public_key)
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))  # clocks a little apart
        .not_valid_after(now + datetime.timedelta(days=days))
    )


def make_ca(days: int = VALID_DAYS, cn: str = "liftnav deployment CA"):
    """A self-signed CA: (certificate, key)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes

    key, now = _key(), datetime.datetime.now(datetime.UTC)
    cert = (
        _builder(cn, _name(cn), key.public_key(), days, now)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_cert_sign=True,
                crl_sign=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .sign(key, hashes.SHA256())
    )
    return cert, key


def make_leaf(ca, cn: str, names: tuple[str, ...] = (), days: int = VALID_DAYS, now=None):
    """A certificate for ``cn`` signed by ``ca`` (certificate, key), valid for the host names
    and IP addresses ``names`` (a router's); ``days`` < 0 makes an expired one (for tests)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes

    ca_cert, ca_key = ca
    key = _key()
    now = now or datetime.datetime.now(datetime.UTC)
    if days < 0:
        now = now + datetime.timedelta(days=days - 1)  # valid from 2 days before to 1 day ago
        days = 1
    alt = []
    for n in ("localhost", *names):
        try:
            alt.append(x509.IPAddress(ipaddress.ip_address(n)))
        except ValueError:
            alt.append(x509.DNSName(n))
    cert = (
        _builder(cn, ca_cert.subject, key.public_key(), days, now)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.SubjectAlternativeName(alt), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    return cert, key


def write_pair(folder: Path, stem: str, pair) -> tuple[Path, Path]:
    cert, key = pair
    (folder / f"{stem}.pem").write_bytes(_pem(cert))
    write_private(folder / f"{stem}-key.pem", _key_pem(key))
    return folder / f"{stem}.pem", folder / f"{stem}-key.pem"


def write_tls(
    folder: Path, subjects: list[str], routers: dict[str, tuple[str, ...]]
) -> dict[str, dict]:
    """The CA and every certificate in ``folder``; ``routers``: router name -> the host names
    and addresses it is reached at. Returns each name's ``transport/link/tls`` config."""
    folder.mkdir(parents=True, exist_ok=True)
    ca = make_ca()
    write_pair(folder, "ca", ca)
    ca_pem = str(folder / "ca.pem")
    out = {}
    for name, names in routers.items():
        cert, key = write_pair(folder, name, make_leaf(ca, name, ("127.0.0.1", *names)))
        out[name] = tls_link(ca_pem, cert, key, listen=True)
    for name in subjects:
        cert, key = write_pair(folder, name, make_leaf(ca, name))
        out[name] = tls_link(ca_pem, cert, key)
    return out


def tls_link(ca: str | Path, cert: str | Path, key: str | Path, listen: bool = False) -> dict:
    """zenoh's ``transport/link/tls`` for one end: mutual TLS against the deployment's CA; a
    router listens with its certificate and shows the same one on the links it opens."""
    conf = {
        "root_ca_certificate": str(ca),
        "enable_mtls": True,
        "connect_certificate": str(cert),
        "connect_private_key": str(key),
        "verify_name_on_connect": True,
    }
    if listen:
        conf.update(listen_certificate=str(cert), listen_private_key=str(key))
    return conf
