"""Every message type refuses what a broken or hostile peer sends (NaN, infinities, strings for numbers, huge and
deep payloads, other message types): a CodecError naming the problem, never another exception; and the session
log writer keeps every such payload on the key's `rejected` channel instead of failing."""

from __future__ import annotations

import io
import itertools

import pytest

from protocols import codec, topics
from protocols.mcap_log import SessionLogWriter
from protocols.message_examples import EXAMPLES, all_message_types
from services.tools.bench.hostile_payloads import FRAME_KINDS, KINDS, frame_mutations, mutations

PER_KIND = 4


@pytest.mark.parametrize("model", all_message_types(), ids=lambda c: c.__name__)
def test_every_mutation_is_refused_with_a_codec_error(model):
    others = [e for m, e in EXAMPLES.items() if m is not model]
    seen = set()
    for kind, payload in itertools.islice(mutations(EXAMPLES[model], others, seed=1), PER_KIND * len(KINDS)):
        seen.add(kind)
        with pytest.raises(codec.CodecError):
            codec.decode(model, payload)
    assert {"nan", "deep_nesting", "huge_string", "random_bytes"} <= seen


def test_every_broken_frame_is_refused_with_a_codec_error():
    header = EXAMPLES[topics.CAMERA_FRAME.model]
    pixels = bytes(header.expected_raw_size_bytes() or 36)
    assert codec.decode_frame(codec.encode_frame(header, pixels))[1] == pixels
    seen = set()
    for kind, payload in itertools.islice(frame_mutations(header, pixels, seed=3), 5 * len(FRAME_KINDS)):
        seen.add(kind)
        with pytest.raises(codec.CodecError):
            codec.decode_frame(payload)
    assert seen == set(FRAME_KINDS)


def test_finite_numbers_only_even_when_constructing():
    from protocols.messages import SE2Pose

    with pytest.raises(ValueError, match="finite"):
        SE2Pose(x_m=float("nan"), y_m=0.0, yaw_rad=0.0)
    with pytest.raises(ValueError):
        SE2Pose(x_m=1e9, y_m=0.0, yaw_rad=0.0)  # no lab is kilometres wide


def test_payloads_too_big_are_refused_before_parsing():
    with pytest.raises(codec.CodecError, match="bytes, more than"):
        codec.decode(topics.EVENT.model, b" " * (codec.MAX_JSON_PAYLOAD_BYTES + 1))
    with pytest.raises(codec.CodecError, match="more than"):
        codec.decode_frame(b"\0" * (codec.MAX_FRAME_PAYLOAD_BYTES + 1))


def test_the_log_writer_keeps_hostile_payloads_as_rejected_and_goes_on():
    writer = SessionLogWriter(io.BytesIO())
    key = topics.OBJECT_POSE.key("lab")
    model = topics.OBJECT_POSE.model
    others = [e for m, e in EXAMPLES.items() if m is not model]
    sent = list(itertools.islice(mutations(EXAMPLES[model], others, seed=2), 3 * len(KINDS)))
    for i, (_, payload) in enumerate(sent):
        writer.write(key, payload, i)
    writer.write(key, codec.encode(EXAMPLES[model]), len(sent))
    writer.write("pushlab/lab/nobody/raw_key", b"[" * 100_000, len(sent) + 1)  # an undeclared key, deep
    assert writer.rejected[key] == len(sent) and writer.counts[key] == 1
    writer.finish()
