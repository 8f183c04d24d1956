"""A corpus of damaged and foreign MCAP files: `logs info` and `logs cat` count what an independent read counts.

The independent read is the `mcap` library's own: the pristine file's chunk index says where the recorder put
each chunk and how many messages it holds (its StreamReader reads them); in the damaged file a chunk counts when
its record header is as written and the StreamReader, validating CRCs, reads it whole at that offset.
"""

from __future__ import annotations

import io
import json
import random
import re
import struct
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from protocols import codec, topics
from protocols.mcap_log import SessionLogWriter, read_bus_messages
from protocols.mcap_recovery import MAGIC
from protocols.message_examples import EXAMPLES
from services.tools.cli import main

LAB = "damage"
MESSAGES = 400
GARBAGE_BYTES = 3000


def _pristine(path: Path) -> None:
    """Four keys, one rejected payload every 50, small chunks so damage hits some and spares others."""
    beat = codec.encode(EXAMPLES[topics.HEARTBEAT.model])
    arm = codec.encode(EXAMPLES[topics.ARM_STATE.model])
    event = codec.encode(EXAMPLES[topics.EVENT.model])
    with open(path, "wb") as stream:
        writer = SessionLogWriter(stream, chunk_size_bytes=4096)
        for i in range(MESSAGES):
            t = 1_000_000_000 + i * 5_000_000
            if i % 50 == 49:
                writer.write(topics.ARM_STATE.key(LAB), b"not json", t)
            elif i % 4 == 0:
                writer.write(topics.HEARTBEAT.key(LAB, "sim"), beat, t)
            elif i % 4 == 3:
                writer.write(topics.EVENT.key(LAB, "robot"), event, t)
            else:
                writer.write(topics.ARM_STATE.key(LAB), arm, t)
        writer.finish()


def _chunks(pristine: bytes) -> list[tuple[int, int, int]]:
    """(start, end, messages) of every chunk record, from the file's own chunk index."""
    summary = make_reader(io.BytesIO(pristine)).get_summary()
    assert summary is not None
    found = []
    for index in summary.chunk_indexes:
        start, end = index.chunk_start_offset, index.chunk_start_offset + index.chunk_length
        found.append((start, end, _stream_count(pristine[start:end])))
    assert sum(n for _, _, n in found) == MESSAGES
    return found


def _stream_count(record: bytes) -> int:
    """Messages the mcap StreamReader reads from one chunk record (CRCs validated); -1 if it cannot."""
    reader = StreamReader(io.BytesIO(record), skip_magic=True, validate_crcs=True)
    count = 0
    try:
        for item in reader.records:
            count += isinstance(item, Message)
    except Exception as exc:
        if "EndOfFile" not in type(exc).__name__:
            return -1
    return count


def _independent_count(
    damaged: bytes, chunks: list[tuple[int, int, int]], pristine: bytes, inserted: tuple[int, int] = (0, 0)
) -> int:
    """Messages of the chunks still whole in `damaged` (where `inserted` = (at, n) bytes were put in, the
    chunks after `at` sit n bytes later)."""
    total = 0
    for start, end, n in chunks:
        shift = inserted[1] if inserted[1] and start >= inserted[0] else 0
        if end + shift > len(damaged) or damaged[start + shift : start + shift + 9] != pristine[start : start + 9]:
            continue
        if _stream_count(damaged[start + shift : end + shift]) == n:
            total += n
    return total


def _flip(data: bytes, offsets: list[int]) -> bytes:
    out = bytearray(data)
    for at in offsets:
        out[at] ^= 0xFF
    return bytes(out)


def _overwrite(data: bytes, at: int, junk: bytes) -> bytes:
    return data[:at] + junk + data[at + len(junk) :]


def _damaged_variants(pristine: bytes, chunks: list[tuple[int, int, int]]) -> dict[str, tuple[bytes, int]]:
    """name -> (file bytes, expected exit code)."""
    rng = random.Random(11)
    k = len(chunks) // 2
    mid_start, mid_end, _ = chunks[k]
    data_end = chunks[-1][1]
    middle = range(len(pristine) // 3, 2 * len(pristine) // 3)
    return {
        "intact": (pristine, 0),
        "cut inside a chunk": (pristine[: (mid_start + mid_end) // 2], 1),
        "cut at a chunk's end": (pristine[: next(s for s, _, _ in chunks if s > mid_end)], 0),
        "cut inside the summary": (pristine[: (data_end + len(pristine)) // 2], 1),
        "one bit flipped in a chunk": (_flip(pristine, [(mid_start + mid_end) // 2]), 1),
        "64 bytes flipped mid-file": (_flip(pristine, sorted(rng.sample(middle, 64))), 1),
        "a corrupt record mid-file": (_overwrite(pristine, mid_start + 40, bytes(200)), 1),
        "a chunk's opcode zeroed": (_overwrite(pristine, mid_start, b"\x00"), 1),
        "a chunk's length made huge": (_overwrite(pristine, mid_start + 1, b"\xff" * 8), 1),
        "garbage between two chunks": (pristine[:mid_start] + rng.randbytes(GARBAGE_BYTES) + pristine[mid_start:], 1),
        "the summary section zeroed": (_overwrite(pristine, data_end + 20, bytes(len(pristine) - data_end - 60)), 1),
        "garbage then the closing magic": (MAGIC + rng.randbytes(5000) + MAGIC, 1),
        "an index's length jumping over a chunk": (_lying_index(pristine, chunks, k), 1),
    }


def _lying_index(pristine: bytes, chunks: list[tuple[int, int, int]], k: int) -> bytes:
    """The message index after chunk k-1 claims a length that ends in the middle of chunk k+1."""
    index_at = chunks[k - 1][1]
    assert pristine[index_at] == 0x07, "a message index follows each chunk"
    lands_at = (chunks[k + 1][0] + chunks[k + 1][1]) // 2
    return _overwrite(pristine, index_at + 1, struct.pack("<Q", lands_at - index_at - 9))


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> tuple[Path, bytes, list[tuple[int, int, int]]]:
    folder = tmp_path_factory.mktemp("mcap_corpus")
    _pristine(folder / "pristine.mcap")
    pristine = (folder / "pristine.mcap").read_bytes()
    return folder, pristine, _chunks(pristine)


@pytest.fixture(autouse=True)
def _wide_console(monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")  # rich folds long type names in an 80-column table


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def _info_count(stdout: str) -> int:
    found = re.search(r": (\d+)\s+messages\s+over", stdout)
    assert found, stdout
    return int(found.group(1))


VARIANTS = (
    "intact",
    "cut inside a chunk",
    "cut at a chunk's end",
    "cut inside the summary",
    "one bit flipped in a chunk",
    "64 bytes flipped mid-file",
    "a corrupt record mid-file",
    "a chunk's opcode zeroed",
    "a chunk's length made huge",
    "garbage between two chunks",
    "the summary section zeroed",
    "garbage then the closing magic",
    "an index's length jumping over a chunk",
)


@pytest.mark.parametrize("name", VARIANTS)
def test_info_and_cat_count_what_an_independent_read_counts(corpus, name, capsys):
    folder, pristine, chunks = corpus
    variants = _damaged_variants(pristine, chunks)
    assert set(variants) == set(VARIANTS)
    data, exit_code = variants[name]
    path = folder / f"{name.replace(' ', '_')}.mcap"
    path.write_bytes(data)
    inserted = (chunks[len(chunks) // 2][0], GARBAGE_BYTES) if name == "garbage between two chunks" else (0, 0)
    expected = _independent_count(data, chunks, pristine, inserted) if data.startswith(pristine[:16]) else 0

    code, out, err = _cli(capsys, "logs", "info", str(path))
    assert code == exit_code, out + err
    assert _info_count(out) == expected
    code, out, err = _cli(capsys, "logs", "cat", str(path))
    assert code == exit_code, err
    assert len(out.splitlines()) == expected
    if exit_code == 1:
        assert re.search(r"bytes [\d,]+-[\d,]+ \([\d,]+ bytes\) skipped: ", err), err
    assert "Traceback" not in out + err


def test_damage_costs_only_the_chunks_it_touches(corpus, capsys):
    folder, pristine, chunks = corpus
    data, _ = _damaged_variants(pristine, chunks)["a corrupt record mid-file"]
    start, end, lost = chunks[len(chunks) // 2]
    path = folder / "one_chunk.mcap"
    path.write_bytes(data)
    assert len(list(read_bus_messages(path))) == MESSAGES - lost
    code, _, err = _cli(capsys, "logs", "cat", str(path))
    skipped = re.search(r"bytes ([\d,]+)-([\d,]+) ", err)
    assert code == 1 and skipped, err
    first, last = (int(g.replace(",", "")) for g in skipped.groups())
    assert first == start and last >= end, "the range starts at the bad chunk and covers it"
    assert last < chunks[len(chunks) // 2 + 1][1], "and ends before the next chunk's end: that one was read"


def test_messages_after_a_lost_channel_record_keep_their_keys_from_the_summary(corpus):
    folder, pristine, chunks = corpus
    start, end, lost = chunks[0]  # the first chunk declares every channel
    path = folder / "first_chunk_lost.mcap"
    path.write_bytes(_overwrite(pristine, start + 40, bytes(end - start - 40)))
    messages = list(read_bus_messages(path))
    assert len(messages) == MESSAGES - lost
    assert {m.role for m in messages} <= {"message", "rejected"}
    assert {m.key for m in messages} == {
        topics.HEARTBEAT.key(LAB, "sim"),
        topics.ARM_STATE.key(LAB),
        topics.EVENT.key(LAB, "robot"),
    }


@pytest.mark.parametrize(
    ("content", "says"),
    [
        (b"", "empty file (0 bytes)"),
        (MAGIC, "no records at all"),
        (MAGIC + MAGIC, "no records at all"),
        (bytes(range(256)) * 4, "not an MCAP file"),
    ],
)
def test_a_file_with_nothing_to_read_is_an_error_with_exit_code_2(tmp_path, content, says, capsys):
    path = tmp_path / "nothing.mcap"
    path.write_bytes(content)
    for command in ("info", "cat"):
        code, out, err = _cli(capsys, "logs", command, str(path))
        assert code == 2 and says in out + err and "ends early" not in out + err


def _foreign(path: Path) -> None:
    """What a ROS 2 recorder writes: ros2msg schemas, CDR messages, slash topics; one of them on a pushlab key."""
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="rosbag2")
        text = writer.register_schema(name="std_msgs/msg/String", encoding="ros2msg", data=b"string data")
        joints = writer.register_schema(
            name="sensor_msgs/msg/JointState", encoding="ros2msg", data=b"string[] name\nfloat64[] position"
        )
        chatter = writer.register_channel(topic="/chatter", message_encoding="cdr", schema_id=text)
        disguised = writer.register_channel(topic=topics.ARM_STATE.key(LAB), message_encoding="cdr", schema_id=joints)
        for i in range(30):
            writer.add_message(chatter, log_time=i, data=b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00", publish_time=i)
            writer.add_message(disguised, log_time=i, data=b"\x00\x01\x00\x00" + bytes(16), publish_time=i)
        writer.finish()


def test_a_foreign_recording_is_read_by_its_own_schemas(tmp_path, capsys):
    path = tmp_path / "ros2.mcap"
    _foreign(path)
    code, out, _ = _cli(capsys, "logs", "info", str(path))
    assert code == 0 and _info_count(out) == 60
    assert "sensor_msgs/msg/JointState" in out and "std_msgs/msg/String" in out
    assert "ArmState" not in out, "a foreign schema on a pushlab key is not labelled with the pushlab type"

    code, out, err = _cli(capsys, "logs", "cat", str(path), "--key", "**/chatter")
    lines = [json.loads(line) for line in out.splitlines()]
    assert code == 0 and len(lines) == 30, err
    assert lines[0] == {
        "log_time_ns": 0,
        "key": "/chatter",
        "payload_bytes": 11,
        "encoding": "cdr",
        "role": "foreign",
        "type": "std_msgs/msg/String",
    }
    code, out, _ = _cli(capsys, "logs", "cat", str(path), "--key", topics.ARM_STATE.key(LAB))
    assert code == 0 and all(json.loads(line)["type"] == "sensor_msgs/msg/JointState" for line in out.splitlines())


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (("--key", ""), "empty chunks"),
        (("--key", "a//b"), "empty chunks"),
        (("--key", "/x"), "leading and trailing slashes"),
        (("--limit", "-1"), "must be 0 or more"),
        (("--limit", "three"), "is not a whole number"),
    ],
)
def test_bad_cat_arguments_are_refused_with_exit_code_2(corpus, argv, says, capsys):
    folder, _, _ = corpus
    with pytest.raises(SystemExit) as refused:
        main(["logs", "cat", str(folder / "pristine.mcap"), *argv])
    assert refused.value.code == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err
