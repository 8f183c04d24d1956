"""Camera frames as ROS 2 `sensor_msgs/msg/Image` / `CompressedImage` in CDR, so Foxglove shows them
from the session MCAP as images (raw pixels stay raw bytes: no base64, no re-encoding)."""

from __future__ import annotations

import struct
from typing import NamedTuple

_SEP = "=" * 80 + "\n"
_HEADER_DEFS = (
    _SEP
    + "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    + _SEP
    + "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
)
IMAGE_SCHEMA_NAME = "sensor_msgs/msg/Image"
IMAGE_SCHEMA = (
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n"
    "uint32 step\nuint8[] data\n" + _HEADER_DEFS
)
COMPRESSED_SCHEMA_NAME = "sensor_msgs/msg/CompressedImage"
COMPRESSED_SCHEMA = "std_msgs/Header header\nstring format\nuint8[] data\n" + _HEADER_DEFS

_CDR_LE = b"\x00\x01\x00\x00"


class _CdrWriter:
    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.size = 0

    def _align(self, n: int) -> None:
        pad = (-self.size) % n
        if pad:
            self._raw(b"\x00" * pad)

    def _raw(self, data: bytes) -> None:
        self.parts.append(data)
        self.size += len(data)

    def u32(self, v: int) -> None:
        self._align(4)
        self._raw(struct.pack("<I", v))

    def i32(self, v: int) -> None:
        self._align(4)
        self._raw(struct.pack("<i", v))

    def u8(self, v: int) -> None:
        self._raw(struct.pack("<B", v))

    def string(self, s: str) -> None:
        data = s.encode() + b"\x00"
        self.u32(len(data))
        self._raw(data)

    def octets(self, data: bytes) -> None:
        self.u32(len(data))
        self._raw(data)

    def bytes(self) -> bytes:
        return _CDR_LE + b"".join(self.parts)


class _CdrReader:
    def __init__(self, data: bytes) -> None:
        if data[:4] != _CDR_LE:
            raise ValueError("not little-endian CDR")
        self.data = memoryview(data)[4:]
        self.pos = 0

    def _align(self, n: int) -> None:
        self.pos += (-self.pos) % n

    def _take(self, n: int) -> bytes:
        if self.pos + n > len(self.data):
            raise ValueError("CDR message truncated")
        out = bytes(self.data[self.pos : self.pos + n])
        self.pos += n
        return out

    def u32(self) -> int:
        self._align(4)
        return int(struct.unpack("<I", self._take(4))[0])

    def i32(self) -> int:
        self._align(4)
        return int(struct.unpack("<i", self._take(4))[0])

    def u8(self) -> int:
        return self._take(1)[0]

    def string(self) -> str:
        n = self.u32()
        return self._take(n)[:-1].decode()

    def octets(self) -> bytes:
        return self._take(self.u32())


class RosImage(NamedTuple):
    stamp_ns: int
    frame_id: str
    encoding: str  # raw pixel encoding, or the compressed format ("png", "jpeg")
    width_px: int
    height_px: int
    data: bytes


def _header(w: _CdrWriter, stamp_ns: int, frame_id: str) -> None:
    w.i32(stamp_ns // 1_000_000_000)
    w.u32(stamp_ns % 1_000_000_000)
    w.string(frame_id)


def encode_image(stamp_ns: int, frame_id: str, encoding: str, width_px: int, height_px: int, data: bytes) -> bytes:
    w = _CdrWriter()
    _header(w, stamp_ns, frame_id)
    w.u32(height_px)
    w.u32(width_px)
    w.string(encoding)
    w.u8(0)
    w.u32(len(data) // height_px if height_px else 0)
    w.octets(data)
    return w.bytes()


def encode_compressed(stamp_ns: int, frame_id: str, fmt: str, data: bytes) -> bytes:
    w = _CdrWriter()
    _header(w, stamp_ns, frame_id)
    w.string(fmt)
    w.octets(data)
    return w.bytes()


def decode_image(payload: bytes) -> RosImage:
    r = _CdrReader(payload)
    stamp_ns = r.i32() * 1_000_000_000 + r.u32()
    frame_id = r.string()
    height, width = r.u32(), r.u32()
    encoding = r.string()
    r.u8()
    r.u32()
    return RosImage(stamp_ns, frame_id, encoding, width, height, r.octets())


def decode_compressed(payload: bytes) -> RosImage:
    r = _CdrReader(payload)
    stamp_ns = r.i32() * 1_000_000_000 + r.u32()
    frame_id = r.string()
    fmt = r.string()
    return RosImage(stamp_ns, frame_id, fmt, 0, 0, r.octets())
