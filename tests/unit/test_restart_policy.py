from lab_config.launcher_block import LauncherConfig
from services.runtime.restart_policy import RestartPolicy


def _policy(**kw):
    cfg = dict(
        restart_backoff_initial_s=0.2,
        restart_backoff_max_s=1.0,
        restart_limit_count=4,
        restart_window_s=60.0,
        stable_after_s=10.0,
    )
    cfg.update(kw)
    return RestartPolicy(LauncherConfig(**cfg))


def test_back_off_doubles_up_to_the_cap():
    policy = _policy()
    delays = [policy.on_exit(now_s=float(i), ran_for_s=1.0) for i in range(4)]
    assert delays == [0.2, 0.4, 0.8, 1.0]


def test_limit_within_window_then_gives_up():
    policy = _policy(restart_limit_count=2)
    assert policy.on_exit(0.0, 1.0) is not None
    assert policy.on_exit(1.0, 1.0) is not None
    assert policy.on_exit(2.0, 1.0) is None


def test_restarts_age_out_of_the_window():
    policy = _policy(restart_limit_count=1, restart_window_s=5.0)
    assert policy.on_exit(0.0, 1.0) is not None
    assert policy.on_exit(1.0, 1.0) is None
    assert policy.on_exit(10.0, 1.0) is not None


def test_a_stable_run_resets_the_back_off():
    policy = _policy()
    policy.on_exit(0.0, 1.0)
    policy.on_exit(1.0, 1.0)
    assert policy.on_exit(30.0, ran_for_s=20.0) == 0.2
