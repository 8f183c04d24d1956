"""Every `pushlab` command (and `python -m services.launcher`) runs through `run_parsed`: what the user got
wrong is one `error:` line and an exit code, never a traceback."""

from __future__ import annotations

import argparse

import pytest

from lab_config import LabConfigError
from protocols.bus import BusError
from services.runtime.commands import run_parsed
from services.runtime.lab_secrets import SecretsError


def _args(outcome: object) -> argparse.Namespace:
    def handler(args: argparse.Namespace, console: object) -> int:
        if isinstance(outcome, BaseException):
            raise outcome
        return int(outcome)  # type: ignore[call-overload]

    return argparse.Namespace(handler=handler)


@pytest.mark.parametrize(
    ("error", "code", "line"),
    [
        (LabConfigError("lab.toml: lab.lab_id: missing"), 2, "error: lab.toml: lab.lab_id: missing"),
        (SecretsError("runs/secrets/demo/ca.pem: unreadable"), 2, "error: runs/secrets/demo/ca.pem: unreadable"),
        (BusError("tcp/127.0.0.1:7447 in use"), 1, "(is another lab using this hub endpoint?)"),
        (BusError("no route"), 1, "error: no route"),
    ],
)
def test_a_user_error_is_one_error_line_and_an_exit_code(capsys, error, code, line):
    assert run_parsed(_args(error)) == code
    out = capsys.readouterr().out
    assert line in out and "Traceback" not in out


def test_the_handlers_code_is_the_exit_code_and_ctrl_c_is_130():
    assert run_parsed(_args(0)) == 0
    assert run_parsed(_args(3)) == 3
    assert run_parsed(_args(KeyboardInterrupt())) == 130


def test_a_bug_is_not_hidden_as_a_user_error():
    with pytest.raises(ZeroDivisionError):
        run_parsed(_args(ZeroDivisionError("a bug")))
