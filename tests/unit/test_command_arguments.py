"""Every `pushlab` command refuses counts, rates and durations that are not what they say: a usage error
(exit 2) naming the argument, never a traceback deep inside a benchmark."""

import pytest

from services.tools.cli import main


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["bench", "fuzz", "--per-key", "-5"], "--per-key: must be 1 or more (got -5)"),
        (["bench", "fuzz", "--rtde-packets", "1e3"], "--rtde-packets: '1e3' is not a whole number"),
        (["bench", "fidelity", "--yaw-step-deg", "0"], "--yaw-step-deg: must be more than 0 and at most 180"),
        (["bench", "fidelity", "--yaw-step-deg", "nan"], "--yaw-step-deg: must be more than 0"),
        (["bench", "fidelity", "--repeats", "1"], "--repeats: must be 2 or more"),
        (["bench", "push", "--pushes", "0"], "--pushes: must be 1 or more"),
        (["bench", "bus", "--count", "0"], "--count: must be 1 or more"),
        (["bench", "sim", "--repeats", "0"], "--repeats: must be 1 or more"),
        (["bench", "localize", "--poses", "x"], "--poses: 'x' is not a whole number"),
        (["calibrate", "--views", "2"], "--views: must be 3 or more"),
        (["up", "--duration-s", "inf"], "--duration-s: must be more than 0"),
        (["demo", "--pushes", "5"], "--pushes: must be 20 to 100000"),
        (["monitor", "--duration-s", "nan"], "--duration-s: must be more than 0"),
        (["logs", "replay", "f.mcap", "--rate", "-1"], "--rate: must be at least 0 and at most 1000"),
        (["bench", "soak", "--pushes", "5"], "--pushes: must be 10 to 1000000"),
        (["bench", "soak", "--sample-period-s", "nan"], "--sample-period-s: must be more than 0 and at most 600"),
        (["keys", "--host", ""], "--host: '' is neither an IP address nor a host name"),
        (["monitor", "--role", "admin"], "--role: invalid choice: 'admin'"),
    ],
)
def test_bad_numbers_on_the_command_line_are_usage_errors(argv, says, capsys):
    with pytest.raises(SystemExit) as refused:
        main(argv)
    assert refused.value.code == 2
    assert says in capsys.readouterr().err
