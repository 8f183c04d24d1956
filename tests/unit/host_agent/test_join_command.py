"""`pushlab host join` refuses a host its lab file does not have, naming the hosts it has, before any bus."""

from __future__ import annotations

from services.runtime.service_processes import lab_file_text
from services.tools.cli import main


def test_a_host_the_lab_file_lacks_is_refused_naming_the_hosts(tmp_path, capsys):
    path = tmp_path / "lab.toml"
    path.write_text(lab_file_text(tmp_path, "t", '[hosts.cell]\nhub_endpoint = "tls/10.0.0.1:7448"\n'))
    assert main(["host", "join", "--config", str(path), "--host", "brain"]) == 2
    out = capsys.readouterr().out
    assert "has no [hosts.brain] block (hosts: cell)" in out
