"""How `pushlab execute` and the demo page say an execution planned: the kept count always, the fallback and
model-switch counts only when there were any."""

from services.planner.lab_commands import plans_phrase


def test_the_phrase_names_fallback_plans_and_switches_only_when_there_were_any() -> None:
    assert plans_phrase(7, 1, 0, 0) == "7 plans (1 kept)"
    assert plans_phrase(7, 1, 2, 0) == "7 plans (1 kept, 2 at the fallback confidence)"
    assert plans_phrase(7, 0, 0, 3) == "7 plans (0 kept), 3 model switches"
    assert plans_phrase(9, 2, 1, 1) == "9 plans (2 kept, 1 at the fallback confidence), 1 model switches"
