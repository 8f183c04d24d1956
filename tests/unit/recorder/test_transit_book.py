"""The recorder's book across hosts: offsets by publisher from the agents' reports, losses as a TransitReport,
and a session log that puts a message at the time it happened on the hub's clock."""

from __future__ import annotations

import io

from lab_config import parse_lab_config
from protocols import codec
from protocols.mcap_log import SessionLogWriter, read_bus_messages
from protocols.messages import Heartbeat, HostReport
from protocols.publish_seq import GapCounter, stamp
from services.recorder.transit_book import TransitBook

LAB = parse_lab_config(
    {
        "lab": {"lab_id": "t"},
        "hosts": {"cell": {"hub_endpoint": "tcp/10.0.0.1:7447"}},
        "services": {"recorder": {}, "sim": {"host": "cell"}},
    },
    source="t.toml",
)


def test_offsets_follow_the_agents_reports_for_every_publisher_of_that_host():
    book = TransitBook(LAB)
    assert not book.on_host_report(HostReport(host="cell", agent_pid=1, seq=0))  # no measurement yet
    report = HostReport(host="cell", agent_pid=1, seq=1, clock_offset_ns=2e9, clock_error_bound_ns=4e4)
    assert book.on_host_report(report) and not book.on_host_report(report.model_copy(update={"seq": 2}))
    assert book.offsets_ns == {"sim": 2e9, "host-cell": 2e9}
    assert not book.on_host_report(HostReport(host="kitchen", agent_pid=1, seq=0, clock_offset_ns=1.0))


def test_losses_become_a_report_and_a_line_only_when_they_grow():
    book = TransitBook(LAB)
    gaps = GapCounter()
    for seq in (0, 1, 5):
        gaps.observe("pushlab/t/sim/heartbeat", stamp(9, seq))
    report = book.report(gaps)
    assert report.lost_count == 3 and report.received_count == 3 and report.keys[0].key == "pushlab/t/sim/heartbeat"
    assert "3 message(s)" in book.new_losses_line(report) and "sim/heartbeat 3" in book.new_losses_line(
        report.model_copy(update={"lost_count": 4})
    )
    assert book.new_losses_line(report) == ""


def test_the_log_puts_a_skewed_hosts_message_when_it_happened(tmp_path):
    book = TransitBook(LAB)
    book.on_host_report(HostReport(host="cell", agent_pid=1, seq=1, clock_offset_ns=2e9, clock_error_bound_ns=0))
    stream = io.BytesIO()
    writer = SessionLogWriter(stream, clock_offsets_ns=book.offsets_ns)
    beat = Heartbeat(service="sim", pid=3, seq=0, period_s=0.5, stamp_ns=12_000_000_000)  # 2 s ahead
    writer.write("pushlab/t/sim/heartbeat", codec.encode(beat), log_time_ns=10_000_100_000)
    writer.write("pushlab/t/recorder/heartbeat", codec.encode(beat), log_time_ns=10_000_200_000)  # not corrected
    writer.finish()
    path = tmp_path / "t.mcap"
    path.write_bytes(stream.getvalue())
    times = [(m.key, m.publish_time_ns) for m in read_bus_messages(path)]
    assert times == [("pushlab/t/sim/heartbeat", 10_000_000_000), ("pushlab/t/recorder/heartbeat", 12_000_000_000)]
