"""`pushlab logs info|cat|replay FILE`: review a session MCAP (also `python -m services.tools.logreview ...`)."""

from __future__ import annotations

import argparse

from rich.console import Console

from lab_config import DEFAULT_CONFIG
from services.runtime.commands import Command, number, whole_number


def _info(args: argparse.Namespace, console: Console) -> int:
    from services.tools.logreview.review import info

    return info(args, console)


def _cat(args: argparse.Namespace, console: Console) -> int:
    from services.tools.logreview.review import cat

    return cat(args, console)


def _replay(args: argparse.Namespace, console: Console) -> int:
    from services.tools.logreview.review import replay_log

    return replay_log(args, console)


def _key_filter(text: str) -> object:
    from protocols.key_expr import KeyExprError, KeyFilter

    try:
        return KeyFilter(text)
    except KeyExprError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _file(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="a session MCAP file")


def _cat_args(p: argparse.ArgumentParser) -> None:
    _file(p)
    p.add_argument("--key", type=_key_filter, default="**", help="key expression filter, e.g. 'pushlab/*/robot/**'")
    p.add_argument("--limit", type=whole_number(0), default=None, help="print at most this many messages")


def _replay_args(p: argparse.ArgumentParser) -> None:
    _file(p)
    p.add_argument("--rate", type=number(0, 1000), default=1.0, help="1 = recorded pace, 0 = as fast as possible")
    p.add_argument("--connect", default=None, help="bus endpoint (default: the lab_config hub)")
    p.add_argument("--config", default=str(DEFAULT_CONFIG))
    p.add_argument("--lab-id", default=None, help="publish under another lab id")
    p.add_argument("--key", type=_key_filter, default="**", help="replay only keys matching this expression")


COMMANDS = (
    Command("info", "channels, counts, rates, duration", _info, _file, group="logs"),
    Command("cat", "dump messages as JSON lines", _cat, _cat_args, group="logs"),
    Command("replay", "publish a log onto the bus again", _replay, _replay_args, group="logs"),
)
