"""How a session of a lab reaches its hub: the client endpoints of a role (its login from the lab's secrets or an
exported credential file, client mode, never listening), and the hub's own security (usrpwd dictionary, TLS
certificate, access control derived from the wiring declarations). With `[bus].access_control = false` nobody
logs in (a test's stand-in hub)."""

from __future__ import annotations

import os
from pathlib import Path

from lab_config import LabConfig
from protocols.bus import Bus, BusEndpoints, HubSecurity
from protocols.wiring import NodeWiring
from services.runtime import lab_secrets
from services.runtime.lab_secrets import Credential

#: set by a host agent for the services it starts: the `[hosts]` machine they run on (its hub endpoint) ...
HOST_ENV = "PUSHLAB_HOST"
#: ... and the host's credential bundle (`pushlab keys --export host:NAME FILE`) their logins come from
HOST_CREDENTIALS_ENV = "PUSHLAB_HOST_CREDENTIALS"


def this_host(lab: LabConfig) -> str:
    """The machine this process runs on: the host agent's `[hosts]` name, else the launcher's."""
    host = os.environ.get(HOST_ENV, "")
    if host and host not in lab.hosts:
        raise lab_secrets.SecretsError(f"{HOST_ENV}={host!r} is not a [hosts] block of {lab.source}")
    return host or lab.launcher.host_name


def client_endpoints(
    lab: LabConfig, role: str, *, connect: str | None = None, credential_file: str | Path | None = None
) -> BusEndpoints:
    """Client mode (a client never listens: nothing can reach it but through the hub) to `connect` or the lab's
    hub, logged in as `role`: from `credential_file` when given (another machine), else this machine's secrets.
    On a `[hosts]` machine (a host agent's child) the hub is the host's endpoint and the login its bundle's."""
    host = this_host(lab)
    on_host = host in lab.hosts
    endpoint = connect or (lab.hosts[host].hub_endpoint if on_host else lab.bus.hub_endpoint)
    credential: Credential | None = None
    if credential_file is not None:
        credential = Credential.from_file(Path(credential_file))
    elif on_host and os.environ.get(HOST_CREDENTIALS_ENV):
        bundle = lab_secrets.HostCredentials.from_file(Path(os.environ[HOST_CREDENTIALS_ENV]))
        credential = bundle.credential(role) if lab.bus.access_control else None
    elif lab.bus.access_control:
        credential = lab_secrets.local_credential(lab, role)
    if credential is None:
        return BusEndpoints(connect=(endpoint,), mode="client")
    tls = endpoint.startswith("tls/")
    return BusEndpoints(
        connect=(endpoint,),
        mode="client",
        login=(credential.role, credential.password),
        root_ca_pem=credential.ca_pem if tls else "",
        client_cert_pem=credential.cert_pem if tls else "",
        client_key_pem=credential.key_pem if tls else "",
    )


def lab_client(
    lab: LabConfig,
    name: str,
    role: str,
    *,
    connect: str | None = None,
    credential_file: str | Path | None = None,
    lab_id: str | None = None,
    wiring: NodeWiring | None = None,
) -> Bus:
    """A tool's bus session (not yet open): `name` is how it appears in keys, `role` what the hub lets it do."""
    endpoints = client_endpoints(lab, role, connect=connect, credential_file=credential_file)
    return Bus(lab_id or lab.lab.lab_id, name, endpoints, wiring=wiring)


def hub_listen_endpoints(lab: LabConfig) -> tuple[str, ...]:
    extra = (lab.bus.remote_listen_endpoint,) if lab.bus.remote_listen_endpoint else ()
    return (lab.bus.hub_endpoint, *extra)


def hub_wirings(lab: LabConfig) -> dict[str, NodeWiring]:
    """The declarations the hub's allow-list is made of: the launcher's, every service pushlab has and each of the
    lab file (enabled or not), so a service started beside a running lab is let in with what it declares."""
    from lab_config.hosts_block import host_role
    from lab_config.service_registry import HOST_AGENT_MODULE, LAUNCHER_MODULE, SERVICE_MODULES, wiring_for

    modules = {"launcher": LAUNCHER_MODULE, **SERVICE_MODULES, **lab.service_modules}
    modules |= {host_role(name): HOST_AGENT_MODULE for name in lab.hosts}
    return {name: wiring_for(module) for name, module in modules.items()}


def client_certificates_required(lab: LabConfig) -> bool:
    """mTLS on the hub's tls/ endpoints: as `[bus].tls_client_certificates` says, else when the lab has hosts."""
    wanted = lab.bus.tls_client_certificates
    return bool(lab.hosts) if wanted is None else wanted


def hub_endpoints(lab: LabConfig) -> BusEndpoints:
    """The hub: a router listening on the lab's endpoints; with access control, usrpwd logins against the lab's
    dictionary, TLS with the lab's certificate, and the allow-list of every role."""
    listen = hub_listen_endpoints(lab)
    if not lab.bus.access_control:
        return BusEndpoints(listen=listen, mode="router")
    from protocols.access_policy import access_control

    folder = lab_secrets.ensure_lab_secrets(lab)
    users = lab_secrets.read_users(folder)
    wirings = hub_wirings(lab)
    security = HubSecurity(
        user=lab_secrets.HUB_ROLE,
        password=users[lab_secrets.HUB_ROLE],
        users_file=str((folder / lab_secrets.USERS_FILE).resolve()),
        access_control=access_control(lab.lab.lab_id, wirings),
        tls_cert_file=str((folder / lab_secrets.HUB_CERT).resolve()),
        tls_key_file=str((folder / lab_secrets.HUB_KEY).resolve()),
        client_ca_file=str((folder / lab_secrets.CA_CERT).resolve()) if client_certificates_required(lab) else "",
    )
    return BusEndpoints(listen=listen, mode="router", hub=security)
