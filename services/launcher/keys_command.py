"""`pushlab keys`: the lab's bus secrets made on purpose (the launcher makes them on first start anyway), with the
addresses remote viewers use in the hub's certificate, and a role's credential exported for another machine."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console

from lab_config import load_lab_config
from services.runtime import lab_secrets


def run_keys(args: argparse.Namespace, console: Console) -> int:
    lab = load_lab_config(args.config)
    folder = lab_secrets.ensure_lab_secrets(lab, tuple(args.host), force=args.force)
    made = "made" if args.force else "ready"
    console.print(f"lab secrets {made}: {folder} (0700; keys and passwords 0600)")
    console.print(f"roles: {', '.join(sorted(lab_secrets.read_users(folder)))}")
    console.print(f"hub certificate names: {', '.join(lab_secrets.hub_hosts(lab, tuple(args.host)))}")
    if args.export:
        role, out = args.export
        path = Path(out)
        if role.startswith(lab_secrets.HOST_EXPORT_PREFIX):
            host = role.removeprefix(lab_secrets.HOST_EXPORT_PREFIX)
            bundle = lab_secrets.host_credentials(lab, host)
            lab_secrets.write_private(path, bundle.to_json())
            console.print(
                f"host {host!r} credentials ({', '.join(bundle.passwords)}) written to {path} (0600): on that "
                f"machine `pushlab host join --host {host} --credentials {path}`"
            )
            return 0
        credential = lab_secrets.exported_credential(lab, role)
        lab_secrets.write_private(path, credential.to_json())
        console.print(f"credential of {role!r} written to {path} (0600): `--credentials {path}` on the other machine")
    return 0
