"""The lab session commands: `pushlab up` (run a lab until Ctrl-C), `pushlab config` (validate a lab_config
file), `pushlab graph` (the dataflow); `pushlab demo` is `services/tools/demo`."""

from __future__ import annotations

import argparse

from rich.console import Console

from lab_config import DEFAULT_CONFIG, load_lab_config
from services.runtime.commands import Command, duration_s


def _up_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--duration-s", type=duration_s, default=None, help="stop after this many seconds")
    p.add_argument("--quiet", action="store_true", help="do not echo service logs (they are still written)")


def _up(args: argparse.Namespace, console: Console) -> int:
    from services.launcher.lab_run import run_lab

    session, code = run_lab(
        load_lab_config(args.config), duration_s=args.duration_s, console=console, echo_logs=not args.quiet
    )
    console.print(f"session folder: {session.directory}")
    return code


def _config_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", nargs="?", default=str(DEFAULT_CONFIG))


def _config(args: argparse.Namespace, console: Console) -> int:
    lab = load_lab_config(args.file)
    console.print(f"{args.file}: ok; lab {lab.lab.lab_id}, services: {', '.join(lab.enabled_services())}")
    return 0


def _graph_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument("--mermaid", default=None, help="also write the graph as a Mermaid flowchart to this file")
    p.add_argument("--dot", default=None, help="also write it as a Graphviz file")
    p.add_argument(
        "--readmes", action="store_true", help="rewrite the I/O table of every service README from its wiring"
    )


def _graph(args: argparse.Namespace, console: Console) -> int:
    from pathlib import Path

    from rich.table import Table

    from services.launcher import lab_graph

    if args.readmes:
        for sw in lab_graph.package_wirings():
            readme = Path(__import__(sw.module, fromlist=["_"]).__file__ or "").parent / "README.md"
            text = readme.read_text()
            new = lab_graph.replace_readme_table(text, lab_graph.readme_table(sw))
            if new != text:
                readme.write_text(new)
                console.print(f"rewrote the table of {readme}")
        return 0
    lab = load_lab_config(args.config)
    services = lab_graph.lab_wirings(lab)
    prefix = f"pushlab/{lab.lab.lab_id}/"
    console.print(
        f"lab {lab.lab.lab_id} ({args.config}): {len(services)} services; keys under {prefix}; notes: the READMEs"
    )
    for sw in services:
        table = Table(title=f"{sw.name}: {sw.wiring.summary}", title_justify="left", box=None, pad_edge=False)
        for col in ("direction", "key", "type", "rate"):
            table.add_column(col, no_wrap=col == "key", overflow="fold")
        for row in lab_graph.rows(sw, lab.lab.lab_id):
            table.add_row(*(cell.replace("`", "").replace(prefix, "") for cell in row[:4]))
        console.print(table)
    console.print("[bold]dataflow[/]")
    for e in lab_graph.edges(services):
        arrow = "..>" if e.kind == "query" else "->"
        console.print(f"  {e.source} {arrow} {e.target}: {e.label}", highlight=False)
    for q in lab_graph.undeclared_queries(services):
        console.print(f"[yellow]note:[/] {q.topic.name} is called but served by no service of this lab")
    for flag, render in ((args.mermaid, lab_graph.mermaid), (args.dot, lab_graph.graphviz)):
        if flag:
            Path(flag).parent.mkdir(parents=True, exist_ok=True)
            Path(flag).write_text(render(services))
            console.print(f"wrote {flag}")
    return 0


def _host(text: str) -> str:
    from lab_config.blocks import check_host

    try:
        return check_host(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _keys_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="lab_config file (default: embedded)")
    p.add_argument(
        "--host", action="append", default=[], type=_host, help="an address remote viewers connect to (repeat)"
    )
    p.add_argument("--force", action="store_true", help="make new secrets (the old passwords stop working)")
    p.add_argument("--export", nargs=2, metavar=("ROLE", "FILE"), help="write ROLE's credential to FILE (0600)")


def _keys(args: argparse.Namespace, console: Console) -> int:
    from services.launcher.keys_command import run_keys

    return run_keys(args, console)


COMMANDS = (
    Command("up", "run a lab session from a lab_config file", _up, _up_arguments),
    Command("keys", "the lab's CA, hub certificate and role passwords; export a credential", _keys, _keys_arguments),
    Command("config", "validate a lab_config file", _config, _config_arguments),
    Command("graph", "the lab's dataflow from the services' wiring declarations", _graph, _graph_arguments),
)
