"""The lab's dataflow from the services' wiring declarations: who publishes what to whom, who serves and calls
which queries, at what rates (from the lab_config), as text, Mermaid, Graphviz, and the I/O table each service
README carries. Pure: no bus, no processes."""

from __future__ import annotations

from dataclasses import dataclass

from lab_config import LabConfig
from lab_config.service_registry import wiring_for
from protocols import topics
from protocols.topics import EACH_SERVICE, QueryTopic, StreamTopic
from protocols.wiring import NodeWiring, Query, Stream
from services.launcher.wiring import WIRING as LAUNCHER_WIRING

README_BEGIN = "<!-- wiring: generated from {file} by `pushlab graph --readmes`; edit that file, not this table -->"
README_END = "<!-- /wiring -->"


@dataclass(frozen=True)
class ServiceWiring:
    name: str
    module: str
    wiring: NodeWiring
    config: object | None  # the service's config block (for rates); None for the launcher


def lab_wirings(lab: LabConfig) -> list[ServiceWiring]:
    """The launcher and every enabled service of the lab, with its declaration."""
    out = [ServiceWiring("launcher", "services.launcher", LAUNCHER_WIRING, lab.launcher)]
    for name in lab.enabled_services():
        module = lab.service_modules[name]
        out.append(ServiceWiring(name, module, wiring_for(module), lab.services[name]))
    return out


def _type(topic: StreamTopic) -> str:
    return f"`{topic.model.__name__}`" + (" + image" if topic.binary else "")


def _query_type(topic: QueryTopic) -> str:
    return f"`{topic.request_model.__name__}` -> `{topic.reply_model.__name__}`"


def _key(topic: StreamTopic | QueryTopic, lab_id: str, service: str) -> str:
    owner = topic.service if topic.service != EACH_SERVICE else service
    return f"pushlab/{lab_id}/{owner}/{topic.name}"


def rate_text(stream: Stream, config: object | None) -> str:
    """'2 Hz (camera.frame_rate_hz)', 'every 0.5 s (status_period_s)', or the declared words."""
    if not stream.rate or config is None or not stream.rate.endswith(("_hz", "_s")):
        return stream.rate
    value: object = config
    for part in stream.rate.split("."):
        value = getattr(value, part, None)
    if not isinstance(value, int | float):
        return stream.rate
    if stream.rate.endswith("_hz"):
        return f"{value:g} Hz" if value > 0 else "on request"
    return f"every {value:g} s"


def rows(sw: ServiceWiring, lab_id: str = "<lab>") -> list[tuple[str, str, str, str, str]]:
    """(direction, key, type, rate, notes) rows for one service."""
    w, out = sw.wiring, []
    if w.subscribes_everything:
        out.append(("subscribes", f"`pushlab/{lab_id}/**`", "any", "", "every key of the lab, raw"))
    for s in w.subscribes:
        key = (
            f"pushlab/{lab_id}/*/{s.topic.name}" if s.topic.service == EACH_SERVICE else _key(s.topic, lab_id, sw.name)
        )
        out.append(("subscribes", f"`{key}`", _type(s.topic), "", s.note or s.topic.description))
    beat = Stream(topics.HEARTBEAT, "heartbeat_period_s" if sw.name != "launcher" else "status_period_s")
    if w.heartbeat:
        out.append(
            (
                "publishes",
                f"`pushlab/{lab_id}/{sw.name}/heartbeat`",
                "`Heartbeat`",
                rate_text(beat, sw.config),
                "liveness, readiness",
            )
        )
    for s in w.publishes:
        out.append(
            (
                "publishes",
                f"`{_key(s.topic, lab_id, sw.name)}`",
                _type(s.topic),
                rate_text(s, sw.config),
                s.note or s.topic.description,
            )
        )
    for q in w.serves:
        key = _key(q.topic, lab_id, sw.name)
        out.append(("serves", f"`{key}`", _query_type(q.topic), "", q.note or q.topic.description))
        out.append(
            ("publishes", f"`{key}/{{request,reply}}`", "the same", "per query", "the served pairs, for the log")
        )
    for q in w.calls:
        out.append(
            ("calls", f"`{_key(q.topic, lab_id, sw.name)}`", _query_type(q.topic), "", q.note or q.topic.description)
        )
    for e in w.external:
        out.append((e.direction, e.what, e.kind, "", e.note))
    return out


def readme_table(sw: ServiceWiring) -> str:
    """The generated I/O table of a service README, with its markers."""
    lines = [README_BEGIN.format(file=f"{sw.module.replace('.', '/')}/wiring.py")]
    lines += ["| direction | key | type | rate | notes |", "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows(sw)]
    lines.append(README_END)
    return "\n".join(lines)


def replace_readme_table(text: str, table: str) -> str:
    """The README text with its generated block replaced (or appended after the first paragraph if absent)."""
    begin = text.find("<!-- wiring:")
    end = text.find(README_END)
    if begin >= 0 and end > begin:
        return text[:begin] + table + text[end + len(README_END) :]
    head, _, rest = text.partition("\n\n")
    return f"{head}\n\n{table}\n\n{rest}" if rest else f"{text.rstrip()}\n\n{table}\n"


@dataclass(frozen=True)
class Edge:
    source: str
    target: str
    label: str
    kind: str  # "stream" | "query" | "everything"


def edges(services: list[ServiceWiring]) -> list[Edge]:
    """Streams from each publisher to each subscriber; queries from each caller to the server (from 'clients'
    when no service of the lab calls it); everything-subscribers get one edge from 'all keys'."""
    out: list[Edge] = []
    for pub in services:
        for s in pub.wiring.publishes:
            for sub in services:
                if sub is not pub and any(t.topic == s.topic for t in sub.wiring.subscribes):
                    out.append(Edge(pub.name, sub.name, f"{s.topic.name}: {s.topic.model.__name__}", "stream"))
        # every service publishes heartbeats: the launcher's subscription
        for sub in services:
            if sub is not pub and any(t.topic.name == "heartbeat" for t in sub.wiring.subscribes):
                out.append(Edge(pub.name, sub.name, "heartbeat", "stream"))
    for server in services:
        for q in server.wiring.serves:
            callers = [c.name for c in services if any(x.topic == q.topic for x in c.wiring.calls)] or ["clients"]
            label = f"{q.topic.name}: {q.topic.request_model.__name__} -> {q.topic.reply_model.__name__}"
            out.extend(Edge(c, server.name, label, "query") for c in callers)
    for sw in services:
        if sw.wiring.subscribes_everything:
            out.append(Edge("all keys", sw.name, "everything", "everything"))
    return out


def _id(name: str) -> str:
    return name.replace(" ", "_").replace("-", "_")


def mermaid(services: list[ServiceWiring]) -> str:
    lines = ["flowchart LR"]
    for sw in services:
        lines.append(f'  {_id(sw.name)}["{sw.name}<br/><small>{sw.wiring.summary}</small>"]')
    for e in edges(services):
        arrow = "-.->" if e.kind == "query" else "==>" if e.kind == "everything" else "-->"
        lines.append(f'  {_id(e.source)} {arrow}|"{e.label}"| {_id(e.target)}')
    return "\n".join(lines) + "\n"


def graphviz(services: list[ServiceWiring]) -> str:
    lines = ["digraph lab {", "  rankdir=LR;", "  node [shape=box, fontname=Helvetica];"]
    for sw in services:
        lines.append(f'  {_id(sw.name)} [label="{sw.name}\\n{sw.wiring.summary}"];')
    for e in edges(services):
        style = {"query": "dashed", "everything": "bold", "stream": "solid"}[e.kind]
        lines.append(f'  {_id(e.source)} -> {_id(e.target)} [label="{e.label}", style={style}];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def undeclared_queries(services: list[ServiceWiring]) -> list[Query]:
    """Queries some service calls that no service of this lab serves."""
    served = {q.topic for sw in services for q in sw.wiring.serves}
    return [q for sw in services for q in sw.wiring.calls if q.topic not in served]


def package_wirings() -> list[ServiceWiring]:
    """Every service package with a README table: the registered services, the launcher, the monitor."""
    from lab_config.service_registry import HOST_AGENT_MODULE, MONITOR_MODULE, SERVICE_MODULES

    out = [
        ServiceWiring("launcher", "services.launcher", LAUNCHER_WIRING, None),
        ServiceWiring("monitor", MONITOR_MODULE, wiring_for(MONITOR_MODULE), None),
        ServiceWiring("host-<name>", HOST_AGENT_MODULE, wiring_for(HOST_AGENT_MODULE), None),
    ]
    out += [ServiceWiring(name, module, wiring_for(module), None) for name, module in SERVICE_MODULES.items()]
    return out
