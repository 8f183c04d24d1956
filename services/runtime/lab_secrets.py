"""The lab's bus secrets: a throwaway certificate authority, the hub's TLS certificate and one password per role,
in a git-ignored folder (`[bus].secrets_dir`/<lab_id>, 0700, every file 0600). The launcher makes them the first
time a lab with access control starts; `pushlab keys` makes them on purpose (with the hub's remote addresses in
its certificate) and exports a role's credential for another machine. Local tools and services read their own
credential from here, so nobody types a password; a remote viewer needs an exported credential file."""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
import secrets
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from lab_config import LabConfig
from lab_config.hosts_block import host_role

USERS_FILE = "users.txt"  # the hub's usrpwd dictionary: one `role:password` line each
CA_CERT = "ca.pem"
CA_KEY = "ca.key"
HUB_CERT = "hub.pem"
HUB_KEY = "hub.key"
HUB_ROLE = "hub"
#: roles beyond the services: operators command the lab, viewers only watch (issue 14)
OPERATOR_ROLE = "operator"
VIEWER_ROLE = "viewer"
CERT_DAYS = 365  # a lab's throwaway CA; `pushlab keys --force` makes a new one


class SecretsError(RuntimeError):
    """Secrets missing, unreadable or malformed: the text says which file and what to run."""


@dataclass(frozen=True)
class Credential:
    """What a client presents to the hub: its role (the usrpwd user name), password and the CA that signed the
    hub's certificate (needed for tls/ endpoints only)."""

    role: str
    password: str
    ca_pem: str = ""
    #: its TLS client certificate and key (PEM), the lab's CA the signer: what a hub requiring mTLS checks
    cert_pem: str = ""
    key_pem: str = ""

    def to_json(self) -> str:
        raw = {"role": self.role, "password": self.password, "ca_pem": self.ca_pem}
        return json.dumps(raw | {"cert_pem": self.cert_pem, "key_pem": self.key_pem}, indent=1)

    @staticmethod
    def from_file(path: Path) -> Credential:
        try:
            raw = json.loads(path.read_text())
            return Credential(
                str(raw["role"]), str(raw["password"]), str(raw.get("ca_pem", "")), str(raw.get("cert_pem", "")),
                str(raw.get("key_pem", "")),
            )  # fmt: skip
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SecretsError(
                f"credential file {path}: {exc} (make one with `pushlab keys --export ROLE FILE`)"
            ) from None


#: prefix of `pushlab keys --export host:NAME FILE`: a host agent's bundle instead of one role's credential
HOST_EXPORT_PREFIX = "host:"


@dataclass(frozen=True)
class HostCredentials:
    """What a host agent takes to another machine: the passwords of its own role and of the services the lab file
    places on that host (no others: it cannot start a service placed elsewhere), and the lab's CA."""

    lab_id: str
    host: str
    passwords: dict[str, str]
    ca_pem: str
    #: the host's TLS client certificate (CN host-<name>) and key: every session of the host presents it
    cert_pem: str = ""
    key_pem: str = ""

    def credential(self, role: str) -> Credential:
        if role not in self.passwords:
            raise SecretsError(
                f"host {self.host!r} holds no credential of {role!r} (it holds {', '.join(sorted(self.passwords))}): "
                "the lab file places that service on another host"
            )
        return Credential(role, self.passwords[role], self.ca_pem, self.cert_pem, self.key_pem)

    def to_json(self) -> str:
        raw = {"lab_id": self.lab_id, "host": self.host, "passwords": self.passwords, "ca_pem": self.ca_pem}
        return json.dumps(raw | {"cert_pem": self.cert_pem, "key_pem": self.key_pem}, indent=1)

    @staticmethod
    def from_file(path: Path) -> HostCredentials:
        try:
            raw = json.loads(path.read_text())
            passwords = {str(k): str(v) for k, v in dict(raw["passwords"]).items()}
            return HostCredentials(
                str(raw["lab_id"]), str(raw["host"]), passwords, str(raw["ca_pem"]), str(raw.get("cert_pem", "")),
                str(raw.get("key_pem", "")),
            )  # fmt: skip
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SecretsError(
                f"host credential file {path}: {exc} (make one with `pushlab keys --export host:NAME FILE`)"
            ) from None


def host_credentials(lab: LabConfig, host: str) -> HostCredentials:
    """The bundle of `host` (a `[hosts]` name) from this machine's secrets."""
    if host not in lab.hosts:
        known = ", ".join(lab.hosts) or "none"
        raise SecretsError(f"the lab file has no [hosts.{host}] (hosts: {known})")
    folder = ensure_lab_secrets(lab)
    users = read_users(folder)
    roles = [host_role(host), *lab.services_on(host)]
    cert, key = issue_client_certificate(folder, host_role(host))
    return HostCredentials(
        lab.lab.lab_id, host, {r: users[r] for r in roles}, (folder / CA_CERT).read_text(), cert, key
    )


def exported_credential(lab: LabConfig, role: str) -> Credential:
    """`role`'s credential for another machine: its password, the CA, and a client certificate of its own."""
    local = local_credential(lab, role)
    cert, key = issue_client_certificate(secrets_folder(lab), role)
    return Credential(local.role, local.password, local.ca_pem, cert, key)


def issue_client_certificate(folder: Path, name: str) -> tuple[str, str]:
    """A TLS client certificate for `name` (its CN), signed by the lab's CA, and its key (PEM): a new one per
    export; valid as long as the CA."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    try:
        ca_key = serialization.load_pem_private_key((folder / CA_KEY).read_bytes(), None)
        ca_cert = x509.load_pem_x509_certificate((folder / CA_CERT).read_bytes())
    except (OSError, ValueError) as exc:
        raise SecretsError(
            f"{folder}: the lab's CA cannot sign a client certificate: {exc} (run `pushlab keys`)"
        ) from None
    if not isinstance(ca_key, ec.EllipticCurvePrivateKey):
        raise SecretsError(f"{folder / CA_KEY}: not the EC key pushlab makes (run `pushlab keys --force`)")
    key = ec.generate_private_key(ec.SECP256R1())
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(ca_cert.not_valid_after_utc)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    pem = serialization.Encoding.PEM
    key_pem = key.private_bytes(pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    return cert.public_bytes(pem).decode(), key_pem.decode()


def write_private(path: Path, text: str) -> None:
    """A secret file other users cannot read (0600), replaced if it exists."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)


def secrets_folder(lab: LabConfig) -> Path:
    return Path(lab.bus.secrets_dir) / lab.lab.lab_id


def lab_roles(lab: LabConfig) -> list[str]:
    """Every user name the hub knows: the launcher, every service pushlab has and each of the file (enabled or
    not: a service switched on later needs no new secrets and no new hub), the operator and the viewer."""
    from lab_config.service_registry import SERVICE_MODULES

    hosts = [host_role(name) for name in lab.hosts]
    return list(dict.fromkeys(["launcher", *SERVICE_MODULES, *lab.services, OPERATOR_ROLE, VIEWER_ROLE, *hosts]))


def hub_hosts(lab: LabConfig, extra: tuple[str, ...] = ()) -> list[str]:
    """Addresses the hub's certificate names: loopback, the hosts of its endpoints (not wildcards), `extra`."""
    hosts = ["127.0.0.1", "localhost"]
    for endpoint in (lab.bus.hub_endpoint, lab.bus.remote_listen_endpoint):
        if endpoint:
            host = endpoint.split("/", 1)[1].rsplit(":", 1)[0].strip("[]")
            if host not in ("0.0.0.0", "::"):
                hosts.append(host)
    return list(dict.fromkeys([*hosts, *extra]))


def ensure_lab_secrets(lab: LabConfig, extra_hosts: tuple[str, ...] = (), force: bool = False) -> Path:
    """The lab's secrets folder, made if missing (or remade with `force`); atomic: a half-written folder is
    never seen, and two launchers racing keep the first one's."""
    folder = secrets_folder(lab)
    if folder.exists() and not force:
        _check_roles(folder, lab_roles(lab))
        return folder
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{lab.lab.lab_id}-", dir=folder.parent))
    try:
        _write_secrets(tmp, lab_roles(lab), hub_hosts(lab, extra_hosts))
        if force and folder.exists():
            shutil.rmtree(folder)
        try:
            tmp.rename(folder)
        except OSError:  # another process made it first: use theirs
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def _check_roles(folder: Path, roles: list[str]) -> None:
    """A folder made for an older lab file may lack a role: add its password (the hub rereads at start)."""
    users = read_users(folder)
    missing = [r for r in roles if r not in users]
    if missing:
        lines = "".join(f"{role}:{secrets.token_urlsafe(24)}\n" for role in missing)
        with (folder / USERS_FILE).open("a") as f:
            f.write(lines)


def read_users(folder: Path) -> dict[str, str]:
    path = folder / USERS_FILE
    try:
        text = path.read_text()
    except OSError as exc:
        raise SecretsError(f"{path}: {exc.strerror or exc} (run `pushlab keys`)") from None
    users: dict[str, str] = {}
    for number, line in enumerate(text.splitlines(), 1):
        if line.strip():
            role, sep, password = line.partition(":")
            if not sep or not role or not password:
                raise SecretsError(f"{path} line {number}: not `role:password`")
            users[role] = password
    return users


def local_credential(lab: LabConfig, role: str) -> Credential:
    """The credential of `role` from this machine's secrets folder (made if the lab has none yet)."""
    folder = ensure_lab_secrets(lab)
    users = read_users(folder)
    if role not in users:
        raise SecretsError(f"{folder / USERS_FILE} has no role {role!r} (roles: {', '.join(sorted(users))})")
    return Credential(role, users[role], (folder / CA_CERT).read_text())


def _write_private(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _write_secrets(folder: Path, roles: list[str], hosts: list[str]) -> None:
    folder.chmod(0o700)
    ca_key, ca_cert, hub_key, hub_cert = _certificates(hosts)
    _write_private(folder / CA_KEY, ca_key)
    _write_private(folder / CA_CERT, ca_cert)
    _write_private(folder / HUB_KEY, hub_key)
    _write_private(folder / HUB_CERT, hub_cert)
    users = {role: secrets.token_urlsafe(24) for role in [HUB_ROLE, *roles]}
    _write_private(folder / USERS_FILE, "".join(f"{r}:{p}\n" for r, p in users.items()).encode())


def _certificates(hosts: list[str]) -> tuple[bytes, bytes, bytes, bytes]:
    """EC P-256 keys (PKCS8 PEM), a self-signed CA, and the hub's certificate with every host as a SAN (the
    client checks the name it connected to)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = datetime.datetime.now(datetime.UTC)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "pushlab lab CA")])
    ca_cert = (
        x509.CertificateBuilder()
        .subject_name(ca_name)
        .issuer_name(ca_name)
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=CERT_DAYS))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    hub_key = ec.generate_private_key(ec.SECP256R1())
    names: list[x509.GeneralName] = []
    for host in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            names.append(x509.DNSName(host))
    hub_cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, HUB_ROLE)]))
        .issuer_name(ca_name)
        .public_key(hub_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=CERT_DAYS))
        .add_extension(x509.SubjectAlternativeName(names), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    pkcs8 = serialization.PrivateFormat.PKCS8
    pem = serialization.Encoding.PEM
    none = serialization.NoEncryption()
    return (
        ca_key.private_bytes(pem, pkcs8, none),
        ca_cert.public_bytes(pem),
        hub_key.private_bytes(pem, pkcs8, none),
        hub_cert.public_bytes(pem),
    )
