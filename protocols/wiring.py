"""What a service is wired to, declared once from `protocols.topics`: the streams it publishes and subscribes to,
the queryables it serves and calls, and its interfaces off the bus (RTDE, files). Each service keeps its
declaration in `services/<name>/wiring.py`; its bus refuses anything undeclared, `pushlab graph` draws the lab
from the declarations and the service READMEs' tables are generated from them."""

from __future__ import annotations

from dataclasses import dataclass

from protocols.topics import EVENT, HEARTBEAT, QueryTopic, StreamTopic


@dataclass(frozen=True)
class Stream:
    """A stream published or subscribed to; `rate` names the config field of the service's block giving its rate
    in Hz (ends in `_hz`), or says when it is sent ("per push", "on request")."""

    topic: StreamTopic
    rate: str = ""
    note: str = ""


@dataclass(frozen=True)
class Query:
    topic: QueryTopic
    note: str = ""


@dataclass(frozen=True)
class External:
    """An interface off the bus: a TCP server, a file written or read."""

    direction: str  # "serves (TCP)", "writes", "reads", "connects (TCP)"
    what: str
    kind: str
    note: str = ""


@dataclass(frozen=True)
class NodeWiring:
    service: str
    summary: str
    publishes: tuple[Stream, ...] = ()
    subscribes: tuple[Stream, ...] = ()
    serves: tuple[Query, ...] = ()
    calls: tuple[Query, ...] = ()
    subscribes_everything: bool = False  # the recorder and the monitor take every key of the lab
    external: tuple[External, ...] = ()
    heartbeat: bool = True  # services publish their heartbeat and events; a read-only client (monitor) nothing

    def _declared(self, topic: StreamTopic, streams: tuple[Stream, ...]) -> bool:
        return any(s.topic == topic for s in streams)

    def may_publish(self, topic: StreamTopic) -> bool:
        """Every service publishes its heartbeat and events; the rest must be declared."""
        return (self.heartbeat and topic in (HEARTBEAT, EVENT)) or self._declared(topic, self.publishes)

    def may_subscribe(self, topic: StreamTopic) -> bool:
        return self.subscribes_everything or self._declared(topic, self.subscribes)

    def may_serve(self, topic: QueryTopic) -> bool:
        return any(q.topic == topic for q in self.serves)

    def may_call(self, topic: QueryTopic) -> bool:
        return any(q.topic == topic for q in self.calls)
