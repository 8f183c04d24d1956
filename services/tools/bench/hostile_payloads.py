"""Payloads a broken or hostile peer sends on a typed key, made from a valid example of the key's message: broken
JSON, wrong types, NaN and infinities, strings for numbers, huge strings and lists, deep nesting, another message
type, random bytes. Every one of them must be refused by the codec (`pushlab bench fuzz`, the contract tests)."""

from __future__ import annotations

import json
import random
from collections.abc import Iterator
from typing import Any

from protocols.messages import Message
from protocols.values import MAX_ITEMS, MAX_TEXT_CHARS

#: kinds of mutation, in the order `mutations` cycles through them
KINDS = (
    "truncated",
    "not_json",
    "wrong_type",
    "nan",
    "infinity",
    "overflow",
    "string_for_number",
    "bool_for_int",
    "float_for_int",
    "huge_string",
    "long_list",
    "deep_nesting",
    "null_field",
    "other_message",
    "random_bytes",
    "extra_field",
)


def _numeric_paths(data: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[tuple[Any, ...], Any]]:
    """Paths to every number (not bool) inside the JSON value."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _numeric_paths(v, (*path, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _numeric_paths(v, (*path, i))
    elif isinstance(data, int | float) and not isinstance(data, bool):
        yield path, data


def _set(data: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    copy = dict(data) if isinstance(data, dict) else list(data)
    copy[path[0]] = _set(data[path[0]], path[1:], value)
    return copy


def _with_raw(data: dict[str, Any], path: tuple[Any, ...], literal: str) -> bytes:
    """The JSON text with the value at `path` replaced by a raw literal (NaN, Infinity, 1e999)."""
    marker = "__pushlab_marker__"
    return json.dumps(_set(data, path, marker)).replace(f'"{marker}"', literal).encode()


def mutations(example: Message, others: list[Message], seed: int = 0) -> Iterator[tuple[str, bytes]]:
    """An endless stream of (kind, payload) for the example's type, each one invalid."""
    rng = random.Random(seed)
    data = json.loads(example.model_dump_json())
    fields = list(data)
    numbers = list(_numeric_paths(data))
    ints = [(p, v) for p, v in numbers if isinstance(v, int)]
    foreign = [o for o in others if set(json.loads(o.model_dump_json())) - set(fields)]
    while True:
        for kind in KINDS:
            payload = _one(kind, rng, data, fields, numbers, ints, foreign)
            if payload is not None:
                yield kind, payload


def _one(
    kind: str,
    rng: random.Random,
    data: dict[str, Any],
    fields: list[str],
    numbers: list[tuple[tuple[Any, ...], Any]],
    ints: list[tuple[tuple[Any, ...], Any]],
    foreign: list[Message],
) -> bytes | None:
    text = json.dumps(data).encode()
    if kind == "truncated":
        return text[: rng.randrange(0, len(text))]
    if kind == "not_json":
        return rng.choice([b"{", b"}{", b"[1,2", b"hello", b"\xff\xfe\x00", b"{'single': 'quotes'}"])
    if kind == "wrong_type":
        field = rng.choice(fields)
        value = data[field]
        wrong = [{"nested": True}, [1, 2, 3], "text", 3.5, True] if not isinstance(value, dict) else [[1], "x", 2]
        bad = [
            w
            for w in wrong
            if type(w) is not type(value)
            and not (isinstance(value, float) and type(w) is int)
            and not (value is None and isinstance(w, int | float))  # a number may be what an optional field holds
        ]
        return json.dumps({**data, field: rng.choice(bad)}).encode()
    if kind in ("nan", "infinity", "overflow"):
        if not numbers:
            return None
        path, _ = rng.choice(numbers)
        literal = {"nan": "NaN", "infinity": rng.choice(["Infinity", "-Infinity"]), "overflow": "1e999"}[kind]
        return _with_raw(data, path, literal)
    if kind == "string_for_number":
        if not numbers:
            return None
        path, value = rng.choice(numbers)
        return json.dumps(_set(data, path, str(value))).encode()
    if kind == "bool_for_int":
        if not ints:
            return None
        path, _ = rng.choice(ints)
        return json.dumps(_set(data, path, rng.choice([True, False]))).encode()
    if kind == "float_for_int":
        if not ints:
            return None
        path, value = rng.choice(ints)
        return json.dumps(_set(data, path, float(value) + 0.5)).encode()
    if kind == "huge_string":
        return json.dumps({**data, rng.choice(fields): "x" * (MAX_TEXT_CHARS + 1 + rng.randrange(10_000))}).encode()
    if kind == "long_list":
        return json.dumps({**data, rng.choice(fields): [0] * (MAX_ITEMS + 1)}).encode()
    if kind == "deep_nesting":
        depth = rng.choice([1_000, 100_000])
        return ("[" * depth + "]" * depth).encode() if rng.random() < 0.5 else b'{"a":' * depth + b"1" + b"}" * depth
    if kind == "null_field":
        return json.dumps({**data, "stamp_ns": None}).encode()
    if kind == "other_message":
        return rng.choice(foreign).model_dump_json().encode() if foreign else None
    if kind == "random_bytes":
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 512)))
    if kind == "extra_field":
        return json.dumps({**data, "unexpected": 1}).encode()
    raise ValueError(f"unknown mutation kind {kind!r}")


#: kinds of broken camera frame (length-prefixed JSON header + pixels), in the order `frame_mutations` cycles
FRAME_KINDS = (
    "empty",
    "short_prefix",
    "header_past_end",
    "header_not_json",
    "header_invalid",
    "pixels_too_few",
    "pixels_too_many",
    "random_bytes",
)


def frame_mutations(header: Any, pixels: bytes, seed: int = 0) -> Iterator[tuple[str, bytes]]:
    """An endless stream of (kind, payload) of broken frames made from a valid `header` (CameraFrameHeader) and
    its `pixels`; each must be refused by `codec.decode_frame`."""
    rng = random.Random(seed)
    head = header.model_dump_json().encode()
    data = json.loads(head)
    while True:
        for kind in FRAME_KINDS:
            yield kind, _frame(kind, rng, head, data, pixels)


def _frame(kind: str, rng: random.Random, head: bytes, data: dict[str, Any], pixels: bytes) -> bytes:
    prefix = len(head).to_bytes(4, "big")
    if kind == "empty":
        return b""
    if kind == "short_prefix":
        return prefix[: rng.randrange(1, 4)]
    if kind == "header_past_end":
        return (len(head) + 1 + rng.randrange(1 << 20)).to_bytes(4, "big") + head
    if kind == "header_not_json":
        junk = bytes(rng.randrange(256) for _ in range(len(head)))
        return prefix + junk + pixels
    if kind == "header_invalid":
        bad = _one(rng.choice(KINDS[:9]), rng, data, list(data), list(_numeric_paths(data)), [], []) or b"{}"
        return len(bad).to_bytes(4, "big") + bad + pixels
    if kind == "pixels_too_few":
        return prefix + head + pixels[: rng.randrange(len(pixels))]
    if kind == "pixels_too_many":
        return prefix + head + pixels + b"\x00" * rng.randrange(1, 64)
    if kind == "random_bytes":
        return bytes(rng.randrange(256) for _ in range(rng.randrange(4, 512)))
    raise ValueError(f"unknown frame mutation kind {kind!r}")
