"""``ma2k certs``: the credentials of the secure profile — a certificate authority and one
key and certificate per role, for mutual TLS.

What a folder of credentials holds (every file PEM)::

    ca.pem                      the CA's certificate: every process trusts it, and only it
    router.pem, router.key      the router's; valid for the hosts and addresses given
    parent.pem, parent.key      ma2k plan (the parent)
    searcher.pem, searcher.key  every ma2k searcher (and ma2k bench bus's probes)
    robotd.pem, robotd.key      ma2k robotd
    observer.pem, observer.key  ma2k record

Each certificate's common name is ``ma2k-<role>``: the router's access control tells the
roles apart by it (:mod:`ma2k_bus.bus.secure`). Private keys are written readable by
their owner alone (0600). The CA's private key is used to sign the set and then
discarded: no one can issue another certificate under this CA, so a leaked key is
revoked by making a new set and replacing the old one everywhere (deploy/README.md).
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Final

from ma2k_bus.errors import ConfigError

#: The roles of the secure profile; each gets a key and a certificate.
ROLES: Final = ("router", "parent", "searcher", "robotd", "observer")
#: The hosts the router's certificate is valid for unless told otherwise.
DEFAULT_HOSTS: Final = ("127.0.0.1", "localhost")
DEFAULT_DAYS: Final = 365
MAX_DAYS: Final = 3650
CA_FILE: Final = "ca.pem"

_DNS_LABEL = re.compile(r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)")


def common_name(role: str) -> str:
    """The common name of ``role``'s certificate (what the access control matches)."""
    return f"ma2k-{role}"


def certificate_file(folder: str | Path, role: str) -> Path:
    return Path(folder) / f"{role}.pem"


def key_file(folder: str | Path, role: str) -> Path:
    return Path(folder) / f"{role}.key"


def files(folder: str | Path) -> list[Path]:
    """Every file a set of credentials in ``folder`` consists of."""
    out = [Path(folder) / CA_FILE]
    for role in ROLES:
        out += [certificate_file(folder, role), key_file(folder, role)]
    return out


def check_host(host: str) -> str:
    """``host`` if it is an IP address or a DNS name; :class:`ConfigError` otherwise."""
    try:
        ipaddress.ip_address(host)
        return host
    except ValueError:
        pass
    name = host[:-1] if host.endswith(".") else host
    if not name or len(name) > 253 or not all(_DNS_LABEL.fullmatch(label) for label in name.split(".")):
        raise ConfigError(f"--host {host!r} is neither an IP address nor a DNS name")
    return host


def make_credentials(folder: str | Path, *, hosts: Sequence[str] = DEFAULT_HOSTS,
                     days: int = DEFAULT_DAYS, force: bool = False, also: Sequence[Path] = ()) -> list[Path]:
    """Write a CA and a key and certificate per role into ``folder`` (created); return the
    files written. The router's certificate is valid for ``hosts`` (IP addresses and DNS
    names), every certificate for ``days`` days from now. ``also`` names more files that
    belong to the set (the caller writes them next): they too are not overwritten.

    :class:`ConfigError` for a bad host or day count, for credentials already in
    ``folder`` (unless ``force``), or when the folder cannot be written; in each case
    before anything is written.
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    if isinstance(days, bool) or not isinstance(days, int) or not 1 <= days <= MAX_DAYS:
        raise ConfigError(f"--days must be a whole number of days, 1..{MAX_DAYS}, not {days!r}")
    hosts = [check_host(h) for h in hosts]
    if not hosts:
        raise ConfigError("the router's certificate needs at least one --host")
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"cannot write the credentials in {out}: it is a file, not a folder")
    present = [p.name for p in (*files(out), *also) if p.exists()]
    if present and not force:
        more = f" and {len(present) - 3} more" if len(present) > 3 else ""
        raise ConfigError(f"{out} already holds credentials ({', '.join(present[:3])}{more}); "
                          "give another --out, or --force to replace them")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".ma2k-certs.probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"cannot write the credentials in {out}: {exc.strerror or exc}") from exc

    now = datetime.datetime.now(datetime.timezone.utc)
    not_before, not_after = now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=days)

    def name(cn: str) -> x509.Name:
        return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "ma2k_bus"),
                          x509.NameAttribute(NameOID.COMMON_NAME, cn)])

    def builder(subject: x509.Name, key: ec.EllipticCurvePrivateKey) -> x509.CertificateBuilder:
        return (x509.CertificateBuilder().subject_name(subject).issuer_name(ca_name)
                .public_key(key.public_key()).serial_number(x509.random_serial_number())
                .not_valid_before(not_before).not_valid_after(not_after)
                .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False))

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = name("ma2k-ca")
    ca = (builder(ca_name, ca_key)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                       data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                       crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
          .sign(ca_key, hashes.SHA256()))
    authority = x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key())
    pem = serialization.Encoding.PEM
    written = [_write(out / CA_FILE, ca.public_bytes(pem), private=False)]
    for role in ROLES:
        key = ec.generate_private_key(ec.SECP256R1())
        usages = [ExtendedKeyUsageOID.CLIENT_AUTH]
        b = (builder(name(common_name(role)), key)
             .add_extension(authority, critical=False)
             .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
             .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                          data_encipherment=False, key_agreement=False, key_cert_sign=False,
                                          crl_sign=False, encipher_only=False, decipher_only=False),
                            critical=True))
        if role == "router":  # the server of every TLS link: valid for the names clients dial
            usages.append(ExtendedKeyUsageOID.SERVER_AUTH)
            b = b.add_extension(x509.SubjectAlternativeName(
                [_alt_name(h) for h in dict.fromkeys(hosts)]), critical=False)
        cert = b.add_extension(x509.ExtendedKeyUsage(usages), critical=False).sign(ca_key, hashes.SHA256())
        written.append(_write(key_file(out, role), key.private_bytes(
            pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()), private=True))
        written.append(_write(certificate_file(out, role), cert.public_bytes(pem), private=False))
    return written


def _alt_name(host: str):  # noqa: ANN202  (an x509.GeneralName)
    from cryptography import x509
    try:
        return x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        return x509.DNSName(host)


def _write(path: Path, data: bytes, *, private: bool) -> Path:
    """Write ``data`` to ``path``, a private key readable by its owner alone from the
    moment it exists (never briefly world-readable)."""
    mode = 0o600 if private else 0o644
    tmp = path.with_name(f".{path.name}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode)
    with os.fdopen(fd, "wb") as f:
        os.fchmod(fd, mode)  # whatever the umask, and whatever an old file's mode was
        f.write(data)
    os.replace(tmp, path)
    return path
