"""The lab's bus secrets: made once, private, with the hub's addresses in its certificate; credentials exported
and read back; a broken credential file is a clear error."""

from __future__ import annotations

import ipaddress
import stat
from pathlib import Path

import pytest
from cryptography import x509

from lab_config import load_lab_config
from lab_config.service_registry import SERVICE_MODULES
from services.runtime import lab_secrets
from services.runtime.service_processes import lab_file_text


def _lab(tmp_path: Path):
    path = tmp_path / "lab.toml"
    text = lab_file_text(tmp_path, "sectest", "[services.recorder]\n")
    path.write_text(text.replace("[bus]\n", '[bus]\nremote_listen_endpoint = "tls/127.0.0.62:7448"\n'))
    return load_lab_config(path)


def test_secrets_are_made_once_private_and_name_every_role(tmp_path: Path) -> None:
    lab = _lab(tmp_path)
    folder = lab_secrets.ensure_lab_secrets(lab)
    assert folder == tmp_path / "secrets" / "sectest"
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    for path in folder.iterdir():
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    users = lab_secrets.read_users(folder)
    assert set(users) == {"hub", "launcher", *SERVICE_MODULES, "operator", "viewer"}
    assert len(set(users.values())) == len(users)  # one password each
    assert lab_secrets.ensure_lab_secrets(lab) == folder
    assert lab_secrets.read_users(folder) == users  # made once: the passwords stay


def test_the_hub_certificate_names_its_endpoints_and_extra_hosts(tmp_path: Path) -> None:
    lab = _lab(tmp_path)
    folder = lab_secrets.ensure_lab_secrets(lab, extra_hosts=("lab-pc.local",))
    cert = x509.load_pem_x509_certificate((folder / lab_secrets.HUB_CERT).read_bytes())
    names = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert set(names.get_values_for_type(x509.IPAddress)) >= {
        ipaddress.ip_address("127.0.0.1"),
        ipaddress.ip_address("127.0.0.62"),
    }
    assert "lab-pc.local" in names.get_values_for_type(x509.DNSName)
    ca = x509.load_pem_x509_certificate((folder / lab_secrets.CA_CERT).read_bytes())
    assert cert.issuer == ca.subject
    cert.verify_directly_issued_by(ca)


def test_a_credential_round_trips_and_a_broken_file_names_itself(tmp_path: Path) -> None:
    lab = _lab(tmp_path)
    viewer = lab_secrets.local_credential(lab, "viewer")
    path = tmp_path / "viewer.json"
    path.write_text(viewer.to_json())
    assert lab_secrets.Credential.from_file(path) == viewer
    path.write_text('{"role": "viewer"}')
    with pytest.raises(lab_secrets.SecretsError, match=r"viewer.json.*password"):
        lab_secrets.Credential.from_file(path)
    with pytest.raises(lab_secrets.SecretsError, match="no role 'admin'"):
        lab_secrets.local_credential(lab, "admin")


def test_a_malformed_users_file_is_a_clear_error(tmp_path: Path) -> None:
    lab = _lab(tmp_path)
    folder = lab_secrets.ensure_lab_secrets(lab)
    (folder / lab_secrets.USERS_FILE).write_text("operator:abc\nbroken line\n")
    with pytest.raises(lab_secrets.SecretsError, match="line 2: not `role:password`"):
        lab_secrets.read_users(folder)
