"""The hub's Zenoh access control, derived from the wiring declarations: default deny, and an allow-list per role.

- a service (its user name is its service name) publishes its own streams, serves its own queryables, and
  subscribes to and calls what its wiring declares;
- the operator subscribes to the whole lab, publishes on it (log replay, fuzzing) and calls every queryable;
- a viewer subscribes to `pushlab/<lab>/**` and calls the read-only queryables only.

Zenoh applies a rule only if its key expression includes the message's key, deny rules first; under default deny
anything no rule allows is dropped at the hub (a put silently, a query with zero replies at once). Declarations
travel too: a client publisher sends only when the hub told it of a subscriber, so every role receives every
subscriber and queryable declaration of the lab (names of keys, never data).
"""

from __future__ import annotations

from typing import Any

from protocols import keys
from protocols.topics import EACH_SERVICE, QUERIES, StreamTopic
from protocols.wiring import NodeWiring

OPERATOR = "operator"
VIEWER = "viewer"


def _rule(rule_id: str, flow: str, messages: list[str], key_exprs: list[str]) -> dict[str, Any]:
    return {
        "id": rule_id,
        "permission": "allow",
        "flows": [flow],
        "messages": messages,
        "key_exprs": sorted(set(key_exprs)),
    }


def _stream_key(topic: StreamTopic, lab_id: str, service: str) -> str:
    return topic.key(lab_id, service if topic.service == EACH_SERVICE else None)


def service_rules(lab_id: str, name: str, wiring: NodeWiring) -> list[dict[str, Any]]:
    """What the service `name` (its name in the lab file) may do at the hub, from its wiring."""
    lab = keys.lab_pattern(lab_id)
    own = [_stream_key(s.topic, lab_id, name) for s in wiring.publishes]
    if wiring.heartbeat:
        own += [keys.make_key(lab_id, name, "heartbeat"), keys.make_key(lab_id, name, "event")]
    served = [q.topic for q in wiring.serves]
    own += [t.key(lab_id) for q in served for t in (q.request_log, q.reply_log)]
    watched = [lab] if wiring.subscribes_everything else [s.topic.pattern(lab_id) for s in wiring.subscribes]
    called = [q.topic.key(lab_id) for q in wiring.calls]
    prefix = f"{name}_"
    rules = [_rule(prefix + "declarations", "egress", ["declare_subscriber", "declare_queryable"], [lab])]
    if own:
        rules.append(_rule(prefix + "publish", "ingress", ["put"], own))
    if watched:
        rules.append(_rule(prefix + "subscribe", "ingress", ["declare_subscriber"], watched))
        rules.append(_rule(prefix + "receive", "egress", ["put"], watched))
    if served:
        keys_served = [q.key(lab_id) for q in served]
        rules.append(_rule(prefix + "serve", "ingress", ["declare_queryable", "reply"], keys_served))
        rules.append(_rule(prefix + "queried", "egress", ["query"], keys_served))
    if called:
        rules.append(_rule(prefix + "call", "ingress", ["query"], called))
        rules.append(_rule(prefix + "answered", "egress", ["reply"], called))
    return rules


def read_only_queries(lab_id: str) -> list[str]:
    return [q.key(lab_id) for q in QUERIES if q.read_only]


def operator_rules(lab_id: str) -> list[dict[str, Any]]:
    lab = keys.lab_pattern(lab_id)
    return [
        _rule("operator_in", "ingress", ["put", "delete", "declare_subscriber", "query"], [lab]),
        _rule("operator_out", "egress", ["put", "delete", "reply", "declare_subscriber", "declare_queryable"], [lab]),
    ]


def viewer_rules(lab_id: str) -> list[dict[str, Any]]:
    lab = keys.lab_pattern(lab_id)
    return [
        _rule("viewer_subscribe", "ingress", ["declare_subscriber"], [lab]),
        _rule("viewer_call", "ingress", ["query"], read_only_queries(lab_id)),
        _rule("viewer_out", "egress", ["put", "delete", "reply", "declare_subscriber", "declare_queryable"], [lab]),
    ]


def access_control(lab_id: str, wirings: dict[str, NodeWiring]) -> dict[str, Any]:
    """The hub's `access_control` block: one subject and policy per service (by its name in the lab file),
    the operator and the viewer."""
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    roles = [(name, service_rules(lab_id, name, w)) for name, w in wirings.items()]
    roles += [(OPERATOR, operator_rules(lab_id)), (VIEWER, viewer_rules(lab_id))]
    for role, role_rules in roles:
        rules += role_rules
        subjects.append({"id": f"{role}_subject", "usernames": [role]})
        policies.append(
            {"id": f"{role}_policy", "rules": [r["id"] for r in role_rules], "subjects": [f"{role}_subject"]}
        )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }
