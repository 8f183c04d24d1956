"""The hub's allow-list derived from the wiring declarations (`protocols.access_policy`), checked with Zenoh's own
rule: a rule applies when its key expression includes the message's key."""

from __future__ import annotations

import json

import zenoh

from lab_config.service_registry import wiring_for
from protocols import topics
from protocols.access_policy import access_control, operator_rules, service_rules, viewer_rules

LAB = "demo"


def _allows(rules: list[dict], flow: str, message: str, key: str) -> bool:
    ke = zenoh.KeyExpr(key)
    return any(
        flow in r["flows"] and message in r["messages"] and any(zenoh.KeyExpr(k).includes(ke) for k in r["key_exprs"])
        for r in rules
    )


def test_the_robot_serves_its_push_and_publishes_only_its_own_streams() -> None:
    rules = service_rules(LAB, "robot", wiring_for("services.robot"))
    push = topics.EXECUTE_PUSH.key(LAB)
    assert _allows(rules, "ingress", "declare_queryable", push) and _allows(rules, "egress", "query", push)
    assert _allows(rules, "ingress", "put", topics.ARM_STATE.key(LAB))
    assert _allows(rules, "ingress", "put", "pushlab/demo/robot/heartbeat")
    assert _allows(rules, "ingress", "put", topics.EXECUTE_PUSH.reply_log.key(LAB))
    assert not _allows(rules, "ingress", "put", topics.OBJECT_POSE.key(LAB))  # the camera's
    assert not _allows(rules, "ingress", "put", "pushlab/demo/sim/heartbeat")  # no spoofing another service
    assert not _allows(rules, "ingress", "declare_queryable", topics.RESET_OBJECT.key(LAB))


def test_a_viewer_watches_the_lab_and_calls_only_read_only_queryables() -> None:
    rules = viewer_rules(LAB)
    assert _allows(rules, "ingress", "declare_subscriber", "pushlab/demo/**")
    assert not _allows(rules, "ingress", "declare_subscriber", "pushlab/**")
    assert _allows(rules, "egress", "put", topics.ARM_STATE.key(LAB))
    for query in topics.QUERIES:
        assert _allows(rules, "ingress", "query", query.key(LAB)) == query.read_only, query.name
    assert not _allows(rules, "ingress", "put", topics.EXECUTE_PUSH.key(LAB))
    assert not _allows(rules, "ingress", "declare_queryable", topics.EXECUTE_PUSH.key(LAB))
    assert {q.name for q in topics.QUERIES if q.read_only} == {"localize", "render_frame", "predict", "plan", "clock"}


def test_the_operator_commands_only_its_own_lab() -> None:
    rules = operator_rules(LAB)
    assert _allows(rules, "ingress", "query", topics.EXECUTE_PUSH.key(LAB))
    assert not _allows(rules, "ingress", "query", topics.EXECUTE_PUSH.key("other"))
    assert not _allows(rules, "ingress", "declare_queryable", topics.EXECUTE_PUSH.key(LAB))  # never a fake server


def test_the_whole_block_is_accepted_by_zenoh() -> None:
    wirings = {name: wiring_for(f"services.{name}") for name in ("recorder", "sim", "robot", "camera", "explorer")}
    block = access_control(LAB, wirings)
    assert block["default_permission"] == "deny"
    assert {s["usernames"][0] for s in block["subjects"]} == {*wirings, "operator", "viewer"}
    ids = [r["id"] for r in block["rules"]]
    assert len(ids) == len(set(ids))
    zenoh.Config.from_json5(json.dumps({"mode": "router", "access_control": block}))  # raises on a bad block
