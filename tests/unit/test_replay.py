from protocols.mcap_log import LoggedMessage
from services.tools.logreview.replay import replay, retarget


class FakeClock:
    def __init__(self):
        self.now = 100.0
        self.sleeps = []

    def __call__(self):
        return self.now

    def sleep(self, s):
        self.sleeps.append(round(s, 6))
        self.now += s


def _msgs():
    return [
        LoggedMessage("pushlab/a/x/heartbeat", 1_000_000_000, b"1", "message"),
        LoggedMessage("pushlab/a/x/heartbeat", 1_500_000_000, b"bad", "rejected"),
        LoggedMessage("pushlab/a/x/heartbeat", 2_000_000_000, b"2", "message"),
        LoggedMessage("pushlab/a/y/event", 4_000_000_000, b"3", "message"),
    ]


def test_recorded_pace_scaled_by_rate_and_rejected_payloads_skipped():
    clock = FakeClock()
    sent = []
    n = replay(_msgs(), lambda k, p: sent.append((k, p)), rate=2.0, clock=clock, sleep=clock.sleep)
    assert n == 3
    assert [p for _, p in sent] == [b"1", b"2", b"3"]
    assert clock.sleeps == [0.5, 1.0]


def test_rate_zero_never_waits_and_lab_id_can_change():
    clock = FakeClock()
    sent = []
    replay(_msgs(), lambda k, p: sent.append(k), rate=0, lab_id="b", clock=clock, sleep=clock.sleep)
    assert clock.sleeps == []
    assert sent[0] == "pushlab/b/x/heartbeat" and sent[-1] == "pushlab/b/y/event"


def test_retarget_leaves_foreign_keys_alone():
    assert retarget("other/key", "b") == "other/key"
    assert retarget("pushlab/a/x/t", None) == "pushlab/a/x/t"
