"""TLS material for the emulator: a throw-away CA and a server certificate it signs.

The Spot SDK connects to ``<address>:<port>`` and sets the TLS target name to the service's authority
(``auth.spot.robot``, ``api.spot.robot``, ``robot-state.spot.robot``, ...), verifying the server certificate against
the CA it was given (``create_standard_sdk(..., cert_resource_glob=CA)``). So the server certificate carries SANs
``*.spot.robot`` plus every authority the emulator's directory lists, and the CA file is what the client needs.

``generate(authorities) -> TlsMaterial`` returns PEM bytes; ``write_ca(path, pem)`` writes the CA atomically.
"""

from __future__ import annotations

import datetime
from dataclasses import dataclass
from pathlib import Path

from spot_vapor.core.atomic import atomic_file

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID


@dataclass(frozen=True)
class TlsMaterial:
    ca_cert_pem: bytes
    server_cert_pem: bytes
    server_key_pem: bytes


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "spot-vapor emulator"),
                      x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def generate(authorities: list[str], valid_days: int = 2) -> TlsMaterial:
    """A fresh CA and a server certificate for ``*.spot.robot`` and ``authorities`` (EC P-256, short-lived)."""
    now = datetime.datetime.now(datetime.timezone.utc) - datetime.timedelta(minutes=5)
    until = now + datetime.timedelta(days=valid_days)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_cert = (x509.CertificateBuilder()
               .subject_name(_name("spot-vapor emulator CA")).issuer_name(_name("spot-vapor emulator CA"))
               .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
               .not_valid_before(now).not_valid_after(until)
               .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
               .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                            content_commitment=False, key_encipherment=False,
                                            data_encipherment=False, key_agreement=False, encipher_only=False,
                                            decipher_only=False), critical=True)
               .sign(ca_key, hashes.SHA256()))
    server_key = ec.generate_private_key(ec.SECP256R1())
    names = ["*.spot.robot"] + sorted(set(authorities))
    server_cert = (x509.CertificateBuilder()
                   .subject_name(_name("api.spot.robot")).issuer_name(ca_cert.subject)
                   .public_key(server_key.public_key()).serial_number(x509.random_serial_number())
                   .not_valid_before(now).not_valid_after(until)
                   .add_extension(x509.SubjectAlternativeName([x509.DNSName(n) for n in names]), critical=False)
                   .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                   .add_extension(x509.ExtendedKeyUsage([x509.oid.ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
                   .sign(ca_key, hashes.SHA256()))
    return TlsMaterial(
        ca_cert_pem=ca_cert.public_bytes(serialization.Encoding.PEM),
        server_cert_pem=server_cert.public_bytes(serialization.Encoding.PEM),
        server_key_pem=server_key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                                serialization.NoEncryption()),
    )


def write_ca(path: str | Path, ca_cert_pem: bytes) -> Path:
    """Write the CA certificate atomically (temp file + rename) and return its path."""
    path = Path(path)
    with atomic_file(path, "wb") as fh:
        fh.write(ca_cert_pem)
    return path
