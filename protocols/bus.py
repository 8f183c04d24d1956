"""The typed bus: Zenoh sessions that publish, subscribe, query and serve pydantic messages.

Everything crossing the bus goes through `protocols.codec`; a payload that does not decode is dropped,
logged with its key and the reason, and counted in `Bus.rejected`; the callback never sees it and the
service keeps running.
"""

from __future__ import annotations

import base64
import json
import logging
import threading
import time
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, TypeVar

import zenoh

from protocols import codec
from protocols.messages.base import Message
from protocols.messages.camera import CameraFrameHeader
from protocols.publish_seq import GapCounter, Numbering
from protocols.topics import QueryTopic, StreamTopic
from protocols.wiring import NodeWiring

log = logging.getLogger("pushlab.bus")

M = TypeVar("M", bound=Message)
Req = TypeVar("Req", bound=Message)
Rep = TypeVar("Rep", bound=Message)

_zenoh_log_started = False


def start_zenoh_log(level: str = "error") -> None:
    """Zenoh's own log (stdout; RUST_LOG overrides `level`, an env-filter like "error,zenoh::net=debug"): once a
    process, before its first session."""
    global _zenoh_log_started
    if not _zenoh_log_started:
        zenoh.init_log_from_env_or(level)
        _zenoh_log_started = True


class BusError(RuntimeError):
    """A bus operation failed: the text names the key and why."""


class QueryTimeout(BusError):
    """No reply came back before the deadline (no queryable, or it did not answer in time)."""


class QueryRefused(QueryTimeout):
    """Zero replies at once: the hub's access control refuses this role the key, or nobody serves it (Zenoh
    answers both the same way, so the text names both)."""


class RemoteError(BusError):
    """The queryable answered with an error instead of a reply."""


class UndeclaredTopic(BusError):
    """A service used a topic its wiring (`services/<name>/wiring.py`) does not declare."""


@dataclass(frozen=True)
class HubSecurity:
    """What makes a session the lab's guarded hub: the usrpwd dictionary its clients log in against, its TLS
    certificate (for tls/ endpoints) and its access-control block (`protocols.access_policy`)."""

    user: str
    password: str
    users_file: str
    access_control: dict[str, Any]
    tls_cert_file: str = ""
    tls_key_file: str = ""
    #: mTLS: a tls/ client must present a certificate this CA signed (a stolen password alone is not enough)
    client_ca_file: str = ""


@dataclass(frozen=True)
class BusEndpoints:
    """Where a session listens and what it connects to. Multicast scouting off. A client presents `login`
    (user, password) when the hub asks for one, and checks a tls/ hub's certificate against `root_ca_pem`."""

    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",)
    mode: str = "peer"
    multicast_scouting: bool = False
    login: tuple[str, str] | None = None
    root_ca_pem: str = ""
    #: a tls/ client's own certificate and key (PEM), for a hub that requires them (mTLS)
    client_cert_pem: str = ""
    client_key_pem: str = ""
    hub: HubSecurity | None = None

    def zenoh_config(self) -> zenoh.Config:
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps(self.mode))
        conf.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast_scouting))
        if self.mode != "client":
            conf.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        if self.login is not None:
            user, password = self.login
            conf.insert_json5("transport/auth/usrpwd", json.dumps({"user": user, "password": password}))
        if self.root_ca_pem:
            ca = base64.b64encode(self.root_ca_pem.encode()).decode()
            conf.insert_json5("transport/link/tls/root_ca_certificate_base64", json.dumps(ca))
        if self.client_cert_pem and self.client_key_pem:
            # Zenoh's client sends its certificate only with enable_mtls set on its side too
            conf.insert_json5("transport/link/tls/enable_mtls", "true")
            for name, pem in (("certificate", self.client_cert_pem), ("private_key", self.client_key_pem)):
                value = base64.b64encode(pem.encode()).decode()
                conf.insert_json5(f"transport/link/tls/connect_{name}_base64", json.dumps(value))
        if self.hub is not None:
            hub = self.hub
            usrpwd = {"user": hub.user, "password": hub.password, "dictionary_file": hub.users_file}
            conf.insert_json5("transport/auth/usrpwd", json.dumps(usrpwd))
            if hub.tls_cert_file:
                tls: dict[str, Any] = {"listen_certificate": hub.tls_cert_file, "listen_private_key": hub.tls_key_file}
                if hub.client_ca_file:
                    tls |= {"enable_mtls": True, "root_ca_certificate": hub.client_ca_file}
                conf.insert_json5("transport/link/tls", json.dumps(tls))
            conf.insert_json5("access_control", json.dumps(hub.access_control))
        return conf


@dataclass
class Subscription:
    """Handle of a subscription; `close()` undeclares it."""

    _inner: Any
    key_expr: str
    received: int = 0
    rejected: int = 0
    #: what this subscription never received, from the publishers' numbers (`protocols/publish_seq.py`)
    gaps: GapCounter = field(default_factory=GapCounter)

    def close(self) -> None:
        self._inner.undeclare()


@dataclass
class TypedPublisher:
    """A declared publisher for one key: cheaper than `Bus.publish` for streams at rate."""

    _inner: Any
    key: str
    topic: StreamTopic
    numbering: Numbering
    sent: int = 0

    def put(self, message: Message) -> None:
        if not isinstance(message, self.topic.model):
            raise TypeError(f"{self.key} carries {self.topic.model.__name__}, not {type(message).__name__}")
        self._inner.put(codec.encode(message), attachment=self.numbering.next_stamp(self.key))
        self.sent += 1

    def wait_for_subscribers(self, timeout_s: float) -> bool:
        """Block until at least one subscriber matches this key (or the timeout); True if one does."""
        deadline = time.monotonic() + timeout_s
        while not self._inner.matching_status.matching:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def put_frame(self, header: CameraFrameHeader, data: bytes) -> None:
        self._inner.put(codec.encode_frame(header, data), attachment=self.numbering.next_stamp(self.key))
        self.sent += 1

    def close(self) -> None:
        self._inner.undeclare()


#: refused payloads logged per key: the first LOG_FIRST, then every LOG_EVERY-th with the running count
LOG_FIRST = 5
LOG_EVERY = 1000


@dataclass
class Bus:
    """One Zenoh session of one service of one lab."""

    lab_id: str
    service: str
    endpoints: BusEndpoints = field(default_factory=BusEndpoints)
    #: when given, every publish, subscribe, serve and query must be declared there (services); None: anything
    wiring: NodeWiring | None = None
    #: payloads refused per key: stream messages that did not decode, and query requests answered "bad request"
    rejected: Counter[str] = field(default_factory=Counter)
    _session: Any = None
    _keep: list[Any] = field(default_factory=list)
    _workers: list[ThreadPoolExecutor] = field(default_factory=list)
    _lock: threading.Lock = field(default_factory=threading.Lock)
    #: this session's numbers on what it publishes (a new publisher id per Bus: a restarted process counts anew)
    numbering: Numbering = field(default_factory=Numbering)

    @property
    def login_role(self) -> str:
        return self.endpoints.login[0] if self.endpoints.login else "(no login)"

    # --- lifecycle ------------------------------------------------------------------------------
    def open(self, *, retry_for_s: float = 0.0) -> Bus:
        """Open the session. A client needs its endpoint up at once: `retry_for_s` keeps trying that long."""
        start_zenoh_log()
        deadline = time.monotonic() + retry_for_s
        while True:
            try:
                self._session = zenoh.open(self.endpoints.zenoh_config())
                return self
            except zenoh.ZError as exc:
                if time.monotonic() >= deadline:
                    where = self.endpoints.connect if self.endpoints.mode == "client" else self.endpoints.listen
                    why = str(exc).split("  at ")[0]
                    login = (
                        f" logged in as {self.login_role!r} (no hub there, or it refused this role's password or, "
                        "for tls/, its certificate)"
                        if self.endpoints.login
                        else " without a login (no hub there, or it wants one: access control is on)"
                        if self.endpoints.mode == "client"
                        else ""
                    )
                    raise BusError(
                        f"cannot open a {self.endpoints.mode} bus session on {list(where)}{login}: {why}"
                    ) from None
                time.sleep(0.1)

    def close(self) -> None:
        for pool in self._workers:
            pool.shutdown(wait=True, cancel_futures=True)
        if self._session is not None and not self._session.is_closed():
            self._session.close()

    def __enter__(self) -> Bus:
        return self.open() if self._session is None else self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def wait_connected(self, timeout_s: float) -> bool:
        """Block until this session has a link to another peer or router (the hub); True if it has."""
        deadline = time.monotonic() + timeout_s
        info = self.session.info
        while not (list(info.peers_zid()) or list(info.routers_zid())):
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    @property
    def session(self) -> zenoh.Session:
        if self._session is None:
            raise BusError("bus is not open")
        return self._session

    # --- streams ----------------------------------------------------------------------------------
    def publish(self, topic: StreamTopic[M], message: M, *, service: str | None = None) -> None:
        self._check("publishes", topic.name, self.wiring.may_publish(topic) if self.wiring else True)
        if not isinstance(message, topic.model):
            raise TypeError(f"{topic.name} carries {topic.model.__name__}, not {type(message).__name__}")
        key = self._own_key(topic, service)
        self.session.put(
            key, codec.encode(message), congestion_control=_congestion(topic), attachment=self.numbering.next_stamp(key)
        )

    def publish_frame(self, topic: StreamTopic[CameraFrameHeader], header: CameraFrameHeader, data: bytes) -> None:
        self._check("publishes", topic.name, self.wiring.may_publish(topic) if self.wiring else True)
        key = self._own_key(topic, None)
        self.session.put(
            key,
            codec.encode_frame(header, data),
            congestion_control=_congestion(topic),
            attachment=self.numbering.next_stamp(key),
        )

    def publisher(self, topic: StreamTopic[M], *, service: str | None = None) -> TypedPublisher:
        self._check("publishes", topic.name, self.wiring.may_publish(topic) if self.wiring else True)
        key = self._own_key(topic, service)
        inner = self.session.declare_publisher(key, congestion_control=_congestion(topic))
        return TypedPublisher(inner, key, topic, self.numbering)

    def subscribe(
        self, topic: StreamTopic[M], callback: Callable[[M, str], None], *, service: str | None = None
    ) -> Subscription:
        """Call `callback(message, key)` for every valid message; invalid ones are dropped and logged."""
        self._check("subscribes to", topic.name, self.wiring.may_subscribe(topic) if self.wiring else True)
        key_expr = topic.key(self.lab_id, service) if service else topic.pattern(self.lab_id)

        def on_payload(key: str, payload: bytes, sub: Subscription) -> None:
            message = codec.decode(topic.model, payload)
            callback(message, key)

        return self._subscribe(key_expr, on_payload)

    def subscribe_frames(
        self, topic: StreamTopic[CameraFrameHeader], callback: Callable[[CameraFrameHeader, bytes, str], None]
    ) -> Subscription:
        self._check("subscribes to", topic.name, self.wiring.may_subscribe(topic) if self.wiring else True)

        def on_payload(key: str, payload: bytes, sub: Subscription) -> None:
            header, data = codec.decode_frame(payload)
            callback(header, data, key)

        return self._subscribe(topic.pattern(self.lab_id), on_payload)

    def subscribe_raw(self, key_expr: str, callback: Callable[[str, bytes], None]) -> Subscription:
        """Undecoded payloads (recorder, monitor); `callback(key, payload)`."""
        self._check("subscribes to", key_expr, self.wiring.subscribes_everything if self.wiring else True)
        return self._subscribe(key_expr, lambda key, payload, sub: callback(key, payload))

    def put_raw(self, key: str, payload: bytes) -> None:
        """Publish bytes as they are (log replay): the key must be a concrete pushlab key."""
        self.session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)

    def _subscribe(self, key_expr: str, on_payload: Callable[[str, bytes, Subscription], None]) -> Subscription:
        sub = Subscription(None, key_expr)

        def on_sample(sample: zenoh.Sample) -> None:
            key = str(sample.key_expr)
            sub.received += 1
            sub.gaps.observe(key, sample.attachment.to_bytes() if sample.attachment is not None else None)
            try:
                on_payload(key, sample.payload.to_bytes(), sub)
            except codec.CodecError as exc:
                sub.rejected += 1
                self._refused(key, "dropped message", exc)
            except Exception:
                log.exception("subscriber callback on %s failed", key)

        sub._inner = self.session.declare_subscriber(key_expr, on_sample)
        return sub

    # --- queries ----------------------------------------------------------------------------------
    def query(self, topic: QueryTopic[Req, Rep], request: Req, *, timeout_s: float) -> Rep:
        """Send `request` and wait at most `timeout_s` for the one reply."""
        self._check("calls", topic.name, self.wiring.may_call(topic) if self.wiring else True)
        if not isinstance(request, topic.request_model):
            raise TypeError(f"{topic.name} takes {topic.request_model.__name__}, not {type(request).__name__}")
        key = topic.key(self.lab_id)
        started = time.monotonic()
        replies = self.session.get(key, payload=codec.encode(request), timeout=timeout_s)
        for reply in replies:
            if reply.ok is not None:
                try:
                    return codec.decode(topic.reply_model, reply.ok.payload.to_bytes())
                except codec.CodecError as exc:
                    raise BusError(f"reply on {key}: {exc}") from None
            text = reply.err.payload.to_string() if reply.err is not None else "empty reply"
            if text == "Timeout" and time.monotonic() - started >= 0.9 * timeout_s:
                break  # zenoh's own error reply when the deadline passes
            raise RemoteError(f"{key}: {text}")
        waited = time.monotonic() - started
        if waited < 0.5 * timeout_s:
            raise QueryRefused(
                f"denied or no queryable: {key} answered nothing after {waited:.2f} s (the hub's access control "
                f"refuses role {self.login_role!r} this key, or no service serves it)"
            )
        raise QueryTimeout(f"no reply on {key} within {timeout_s:g} s (no queryable, or it did not answer)")

    def serve(self, topic: QueryTopic[Req, Rep], handler: Callable[[Req], Rep], *, workers: int = 1) -> None:
        """Answer queries on `topic` with `handler`, on worker threads so Zenoh's threads never block.

        A request that does not decode, or a handler that raises, gets an error reply naming the reason.
        Each answered pair is also published on the topic's request/reply log streams.
        """
        self._check("serves", topic.name, self.wiring.may_serve(topic) if self.wiring else True)
        key = topic.key(self.lab_id)
        pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix=f"serve-{topic.name}")
        self._workers.append(pool)
        request_log = topic.request_log.key(self.lab_id)
        reply_log = topic.reply_log.key(self.lab_id)

        def answer(query: zenoh.Query) -> None:
            try:
                payload = query.payload.to_bytes() if query.payload is not None else b""
                try:
                    request = codec.decode(topic.request_model, payload)
                except codec.CodecError as exc:
                    self._refused(key, "refused query", exc)
                    query.reply_err(f"bad request: {exc}".encode())
                    return
                try:
                    reply = handler(request)
                except LookupError as exc:  # nothing to answer with (no model yet, an unknown id): said, not a fault
                    log.debug("%s: %s", key, exc)
                    query.reply_err(f"{type(exc).__name__}: {exc}".encode())
                    return
                except Exception as exc:
                    log.exception("handler for %s failed", key)
                    query.reply_err(f"{type(exc).__name__}: {exc}".encode())
                    return
                encoded = codec.encode(reply)
                query.reply(key, encoded)
                block = zenoh.CongestionControl.BLOCK
                for log_key, data in ((request_log, payload), (reply_log, encoded)):
                    self.session.put(
                        log_key, data, congestion_control=block, attachment=self.numbering.next_stamp(log_key)
                    )
            except Exception:
                log.exception("answering a query on %s failed", key)
            finally:
                query.drop()

        def on_query(query: zenoh.Query) -> None:
            pool.submit(answer, query)

        self._keep.append(self.session.declare_queryable(key, on_query))

    # --- helpers ----------------------------------------------------------------------------------
    def _refused(self, key: str, what: str, exc: Exception) -> None:
        """Count a refused payload; log the first few per key, then one line per LOG_EVERY (a hostile peer must
        not be able to fill the disk through our log)."""
        with self._lock:
            self.rejected[key] += 1
            count = self.rejected[key]
        if count <= LOG_FIRST or count % LOG_EVERY == 0:
            more = "" if count <= LOG_FIRST else f" ({count} refused on this key so far; 1 in {LOG_EVERY} logged)"
            log.error("%s on %s: %s%s", what, key, str(exc)[:300], more)

    def _check(self, verb: str, what: str, allowed: bool) -> None:
        if not allowed:
            raise UndeclaredTopic(
                f"{self.service} {verb} {what!r}, which its wiring (services/{self.service}/wiring.py) does not declare"
            )

    def _own_key(self, topic: StreamTopic, service: str | None) -> str:
        return topic.key(self.lab_id, service or self.service)


def _congestion(topic: StreamTopic) -> zenoh.CongestionControl:
    return zenoh.CongestionControl.DROP if topic.drop_when_congested else zenoh.CongestionControl.BLOCK
