"""A burst of SIGTERMs while the main thread and 50 others wait on the stop Event: it is set once the first one is
relayed, the handler never blocks, the old handlers come back. (The deadlock this replaces, `Event.set` in a
handler re-entered by a second signal, hung the hub and the recorder after SIGKILLed launchers under CI load, seen
with py-spy; it could not be provoked on demand here, so this checks the mechanism, not the old failure.)"""

from __future__ import annotations

import subprocess
import sys

from tests.helpers import REPO

PROGRAM = """
import os, signal, threading, time
from services.runtime.stop_signals import stop_on_signals
stop = threading.Event()
seen = []
restore = stop_on_signals(stop, on_signal=seen.append)
waiters = [threading.Thread(target=stop.wait, daemon=True) for _ in range(50)]  # a heartbeat thread waits too
for w in waiters:
    w.start()
def burst():
    for _ in range(200):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.00001)
sender = threading.Thread(target=burst)
sender.start()
deadline = time.monotonic() + 5
while not stop.wait(0.0001) and time.monotonic() < deadline:
    pass
while sender.is_alive():  # the main thread keeps taking the Event's lock while signals arrive
    stop.wait(0.0001)
restore()
assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
print("stopped" if stop.is_set() and seen[0] == signal.SIGTERM else "not stopped")
"""


def test_a_burst_of_signals_sets_the_event_and_deadlocks_nothing() -> None:
    out = subprocess.run([sys.executable, "-c", PROGRAM], cwd=REPO, capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "stopped"
