import struct

import pytest

from protocols import codec
from protocols.messages import CameraFrameHeader, CameraIntrinsics, Heartbeat


def _header(**kw):
    base = dict(
        camera="front",
        seq=3,
        width_px=4,
        height_px=2,
        encoding="rgb8",
        intrinsics=CameraIntrinsics(fx_px=500, fy_px=500, cx_px=2, cy_px=1),
    )
    base.update(kw)
    return CameraFrameHeader(**base)


def test_json_round_trip_keeps_every_field():
    beat = Heartbeat(service="sim", pid=12, seq=4, period_s=0.5, state="degraded", detail="slow")
    assert codec.decode(Heartbeat, codec.encode(beat)) == beat


def test_invalid_payload_names_model_and_field():
    with pytest.raises(codec.CodecError, match=r"Heartbeat: .*pid"):
        codec.decode(Heartbeat, b'{"service":"x","pid":"not a pid","seq":0,"period_s":1}')
    with pytest.raises(codec.CodecError, match="Invalid JSON"):
        codec.decode(Heartbeat, b"\xff\x00garbage")
    with pytest.raises(codec.CodecError, match="colour: Extra inputs"):
        codec.decode(Heartbeat, b'{"service":"x","pid":1,"seq":0,"period_s":1,"colour":"red"}')


def test_frame_round_trip_is_binary_not_base64():
    pixels = bytes(range(24))
    sent = _header()
    payload = codec.encode_frame(sent, pixels)
    assert payload.endswith(pixels)
    header, data = codec.decode_frame(payload)
    assert header == sent and data == pixels


def test_frame_with_wrong_pixel_count_is_refused_both_ways():
    with pytest.raises(codec.CodecError, match="needs 24 bytes, got 23"):
        codec.encode_frame(_header(), bytes(23))
    good = codec.encode_frame(_header(), bytes(24))
    with pytest.raises(codec.CodecError, match="needs 24 bytes, got 23"):
        codec.decode_frame(good[:-1])


def test_truncated_frames_are_refused():
    with pytest.raises(codec.CodecError, match="shorter than its length prefix"):
        codec.decode_frame(b"\x00\x01")
    with pytest.raises(codec.CodecError, match="runs past the payload"):
        codec.decode_frame(struct.pack(">I", 1000) + b"{}")


def test_compressed_frames_accept_any_size():
    header = _header(encoding="png")
    assert codec.decode_frame(codec.encode_frame(header, b"\x89PNG..."))[1] == b"\x89PNG..."
