"""Bad input across hosts: offsets that are NaN, inf or more than a day, bad joins, a skewed clock set wrong,
credential bundles that are not ones: each refused naming what is wrong."""

from __future__ import annotations

import json

import pytest

from protocols import codec
from protocols.message_examples import EXAMPLES
from protocols.messages import HostClock, HostReport, JoinRequest
from protocols.messages.base import CLOCK_SKEW_ENV, _clock_skew_ns
from services.runtime.lab_secrets import HostCredentials, SecretsError


@pytest.mark.parametrize("offset", ["NaN", "Infinity", "-Infinity", 1e30, -9e13])
def test_a_report_with_an_offset_no_clock_has_is_refused(offset):
    report = json.loads(codec.encode(EXAMPLES[HostReport]))
    report["clock_offset_ns"] = offset
    with pytest.raises(codec.CodecError, match="clock_offset_ns"):
        codec.decode(HostReport, json.dumps(report).encode())
    with pytest.raises(ValueError, match="offset_ns"):
        HostClock(host="cell", offset_ns=float(offset), error_bound_ns=0.0)


@pytest.mark.parametrize(
    ("field", "value"), [("lab_digest", "not-a-digest"), ("host", "Cell Two"), ("agent_pid", -1), ("host", "")]
)
def test_a_join_with_a_bad_field_is_refused_naming_it(field, value):
    join = json.loads(codec.encode(EXAMPLES[JoinRequest])) | {field: value}
    with pytest.raises(codec.CodecError, match=field):
        codec.decode(JoinRequest, json.dumps(join).encode())


@pytest.mark.parametrize(("text", "says"), [("2s", "not an integer"), ("1e9", "not an integer"),
                                             (str(2 * 86_400 * 10**9), "more than a day")])  # fmt: skip
def test_a_clock_skew_set_wrong_is_refused_naming_the_variable(monkeypatch, text, says):
    monkeypatch.setenv(CLOCK_SKEW_ENV, text)
    with pytest.raises(ValueError, match=f"{CLOCK_SKEW_ENV}.*{says}"):
        _clock_skew_ns()
    monkeypatch.setenv(CLOCK_SKEW_ENV, " -2000000000 ")
    assert _clock_skew_ns() == -2_000_000_000


@pytest.mark.parametrize("content", ["", "[1, 2]", '{"lab_id": "t"}', '{"lab_id": "t", "host": "c", "passwords": 3}'])
def test_a_bundle_that_is_not_one_is_a_clear_error(tmp_path, content):
    path = tmp_path / "cell.json"
    path.write_text(content)
    with pytest.raises(SecretsError, match=f"host credential file {path}.*pushlab keys --export host:NAME"):
        HostCredentials.from_file(path)
    with pytest.raises(SecretsError, match="host credential file"):
        HostCredentials.from_file(tmp_path / "missing.json")
