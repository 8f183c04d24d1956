"""The recorder's view across machines: which host each publisher runs on and that host's clock offset (from its
agent's reports), so the log can put each message at the time it happened on the hub's clock; and what never
arrived, from the publishers' numbers. Pure: reports and counts in, offsets and a TransitReport out."""

from __future__ import annotations

from lab_config import LabConfig
from lab_config.hosts_block import HOST_ROLE_PREFIX
from protocols.messages import HostClock, HostReport, KeyLoss, TransitReport
from protocols.publish_seq import GapCounter

MAX_KEYS = 200


class TransitBook:
    def __init__(self, lab: LabConfig) -> None:
        self.lab = lab
        self.clocks: dict[str, HostClock] = {}
        #: publisher (service or host agent, as in its keys) -> its host's offset; shared with the log writer
        self.offsets_ns: dict[str, float] = {}
        self._reported_lost = 0

    def on_host_report(self, report: HostReport) -> bool:
        """Take an agent's offset; True when it changed what the log corrects by."""
        if report.host not in self.lab.hosts or report.clock_offset_ns is None:
            return False
        clock = HostClock(
            host=report.host, offset_ns=report.clock_offset_ns, error_bound_ns=report.clock_error_bound_ns or 0.0
        )
        if self.clocks.get(report.host) == clock:
            return False
        self.clocks[report.host] = clock
        for service in self.lab.services_on(report.host):
            self.offsets_ns[service] = clock.offset_ns
        self.offsets_ns[f"{HOST_ROLE_PREFIX}{report.host}"] = clock.offset_ns
        return True

    def report(self, gaps: GapCounter) -> TransitReport:
        lost = sorted(gaps.lost_by_key().items(), key=lambda kv: -kv[1])
        total_lost, out_of_order = gaps.totals()
        return TransitReport(
            received_count=sum(gaps.received.values()),
            lost_count=total_lost,
            out_of_order_count=out_of_order,
            keys=tuple(
                KeyLoss(key=k, lost_count=n, out_of_order_count=gaps.out_of_order.get(k, 0)) for k, n in lost[:MAX_KEYS]
            ),
            hosts=tuple(self.clocks[h] for h in sorted(self.clocks)),
        )

    def new_losses_line(self, report: TransitReport) -> str:
        """A line for the recorder's log when more was lost since the last one (its host's combined log)."""
        if report.lost_count <= self._reported_lost:
            return ""
        self._reported_lost = report.lost_count
        worst = ", ".join(f"{k.key.split('/', 2)[-1]} {k.lost_count}" for k in report.keys[:6])
        n = report.lost_count
        return f"lost in transit so far: {n} message(s) numbered by their publishers never arrived ({worst})"
