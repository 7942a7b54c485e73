"""Per-run mutual TLS material, made with `cryptography` (pure apart from writing files).

One CA per run (EC P-256) signs one leaf certificate per process: the router (its subject
alternative names are the hosts and addresses clients dial), the supervisor, the tracker and
each robot (CN = its ACL subject, e.g. ``robot-r1``). The CA's private key is never written:
once the run's certificates exist nobody, not even the supervisor, can mint another. Each
process gets a bundle folder (mode 0700) with ``key.pem``, ``cert.pem`` and ``ca.pem`` (0600).
"""

from __future__ import annotations

import datetime as dt
import ipaddress
from dataclasses import dataclass
from pathlib import Path

# cryptography is imported where certificates are made or read, not by every process that
# only passes a bundle's paths to zenoh (agents start faster without it)

KEY, CERT, CA = "key.pem", "cert.pem", "ca.pem"
VALIDITY = dt.timedelta(days=30)  # longer than any run fleet accepts (1e6 s)


@dataclass(frozen=True)
class Bundle:
    """A process's TLS identity: the paths zenoh's transport/link/tls reads."""

    folder: Path

    def __post_init__(self):
        object.__setattr__(self, "folder", Path(self.folder))

    @property
    def key(self) -> Path:
        return self.folder / KEY

    @property
    def cert(self) -> Path:
        return self.folder / CERT

    @property
    def ca(self) -> Path:
        return self.folder / CA

    def exists(self) -> bool:
        return self.key.is_file() and self.cert.is_file() and self.ca.is_file()

    def common_name(self) -> str:
        from cryptography import x509
        from cryptography.x509.oid import NameOID

        cert = x509.load_pem_x509_certificate(self.cert.read_bytes())
        return cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value


def _name(cn: str):
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "fleet"),
                      x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _san(hosts) -> list:
    from cryptography import x509

    out: list = []
    for h in dict.fromkeys(hosts):
        try:
            out.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            out.append(x509.DNSName(h))
    return out


def make_ca(run: str, now: dt.datetime | None = None):
    """(private key, certificate) of a fresh CA for one run."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.hazmat.primitives.asymmetric import ec

    now = now or dt.datetime.now(dt.timezone.utc)
    key = ec.generate_private_key(ec.SECP256R1())
    name = _name(f"fleet run {run} CA")
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(hours=1)).not_valid_after(now + VALIDITY)
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                         crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .sign(key, hashes.SHA256()))
    return key, cert


def make_leaf(cn: str, ca_key, ca_cert, hosts=(), now: dt.datetime | None = None):
    """(private key, certificate) of one process, signed by the run's CA. hosts go in the
    subject alternative names (the router's: what clients dial; a client's: its CN)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID

    now = now or dt.datetime.now(dt.timezone.utc)
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (x509.CertificateBuilder().subject_name(_name(cn)).issuer_name(ca_cert.subject)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(hours=1)).not_valid_after(now + VALIDITY)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.SubjectAlternativeName(_san(list(hosts) or [cn])), critical=False)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA256()))
    return key, cert


def pem_key(key) -> bytes:
    from cryptography.hazmat.primitives import serialization

    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def pem_cert(cert) -> bytes:
    from cryptography.hazmat.primitives import serialization

    return cert.public_bytes(serialization.Encoding.PEM)


def write_bundles(folder: Path, run: str, subjects: list[str], router_hosts) -> dict[str, Bundle]:
    """A CA and one bundle per subject (plus 'router') under folder, all private. The CA key is
    dropped when this returns."""
    from fleet.wire.acl import make_private_dir, write_secret  # one place makes secret files and folders

    ca_key, ca_cert = make_ca(run)
    ca_pem = pem_cert(ca_cert)
    bundles = {}
    for subject in ["router", *subjects]:
        if subject == "router":
            hosts = ["localhost", "127.0.0.1", *router_hosts]
        elif subject.startswith("relay-"):  # a relay listens on loopback for this host's agents
            hosts = [subject, "localhost", "127.0.0.1"]
        else:
            hosts = [subject]
        key, cert = make_leaf(subject, ca_key, ca_cert, hosts)
        b = Bundle(make_private_dir(Path(folder) / subject))
        write_secret(b.key, pem_key(key).decode())
        write_secret(b.cert, pem_cert(cert).decode())
        write_secret(b.ca, ca_pem.decode())
        bundles[subject] = b
    return bundles
