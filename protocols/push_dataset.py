"""The push dataset on disk: the one definition its writer (the explorer) and its readers (the learner, reviews)
share. One folder per dataset:

    <dataset>/card.json                          what it is: format + version, protocol, object, config, counts
    <dataset>/samples/part-<writer>-<n>.parquet  one row per push: the columns of thesis 3.2.1 plus ids, stamps
    <dataset>/samples/journal-<writer>.jsonl     the newest rows of a running writer, not yet in a part
    <dataset>/snapshots/<sample_id>_<when>.jpg   the three snapshots of each push (before, contact, after)

Each writer (one per robot of a farm) owns its parts and its journal, so several write one dataset without
locks. A sample is written when its journal line is on disk (flushed and fsynced); every `part_size` samples the
journal becomes a part (a temporary file, fsynced, renamed into place) and is emptied. A crash therefore loses no
written sample: a torn last journal line is a sample never written, and rows of a journal that already reached a
part are dropped when the writer opens again, so none is duplicated. Readers read the parts and the journals;
pandas or pyarrow alone read the parts (`pandas.read_parquet("<dataset>/samples")`), which hold every sample once
the writer has closed. Reading checks the format and version of the card and of every part and names the file
that is wrong.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from protocols.json_files import read_json_object, validation_problem
from protocols.messages import PushSample, PushSpec, SE2Pose

FORMAT = "pushlab.push_dataset"
VERSION = 2
CARD_FILE = "card.json"
SAMPLES_DIR = "samples"
SNAPSHOTS_DIR = "snapshots"
_PART = re.compile(r"^part-([a-z0-9][a-z0-9_]*)-(\d{6})\.parquet$")
_JOURNAL = re.compile(r"^journal-([a-z0-9][a-z0-9_]*)\.jsonl$")
WRITER_NAME = re.compile(r"^[a-z0-9][a-z0-9_]*$")

SCHEMA = pa.schema(
    [
        pa.field("sample_id", pa.string(), nullable=False),
        pa.field("dataset", pa.string(), nullable=False),
        pa.field("session", pa.string(), nullable=False),
        pa.field("robot", pa.string(), nullable=False),
        pa.field("stamp_ns", pa.int64(), nullable=False),  # P' localised
        pa.field("start_stamp_ns", pa.int64(), nullable=False),  # P localised
        pa.field("push_started_ns", pa.int64(), nullable=False),
        pa.field("contact_ns", pa.int64(), nullable=False),
        pa.field("push_finished_ns", pa.int64(), nullable=False),
        pa.field("protocol", pa.int8(), nullable=False),
        pa.field("object_variant", pa.string(), nullable=False),
        pa.field("zone", pa.string(), nullable=False),
        # the push (thesis 3.1): approach point A, inward normal alpha, push angle beta, distance d
        pa.field("border_param", pa.float64(), nullable=False),
        pa.field("approach_x_m", pa.float64(), nullable=False),
        pa.field("approach_y_m", pa.float64(), nullable=False),
        pa.field("approach_normal_rad", pa.float64(), nullable=False),
        pa.field("push_angle_rad", pa.float64(), nullable=False),
        pa.field("distance_m", pa.float64(), nullable=False),
        # the start pose P and the result pose P' (table frame)
        pa.field("start_x_m", pa.float64(), nullable=False),
        pa.field("start_y_m", pa.float64(), nullable=False),
        pa.field("start_yaw_rad", pa.float64(), nullable=False),
        pa.field("result_x_m", pa.float64(), nullable=False),
        pa.field("result_y_m", pa.float64(), nullable=False),
        pa.field("result_yaw_rad", pa.float64(), nullable=False),
        pa.field("rejections_count", pa.int32(), nullable=False),
        pa.field("interventions_count", pa.int32(), nullable=False),
        pa.field("localize_retries_count", pa.int32(), nullable=False),
        pa.field("snapshot_files", pa.list_(pa.string()), nullable=False),
    ],
    metadata={b"format": FORMAT.encode(), b"version": str(VERSION).encode()},
)


class DatasetFormatError(ValueError):
    """A dataset folder or file that is not a pushlab push dataset of a version this code reads."""


class DatasetCard(BaseModel):
    """The small JSON card beside the samples."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    format: str = FORMAT
    version: int = VERSION
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
    protocol: int = Field(ge=1, le=4, description="thesis table 3.1")
    object_variant: str
    created_ns: int = Field(ge=0)
    config: dict[str, Any] = Field(default_factory=dict, description="how the samples were collected")
    counts: dict[str, int] = Field(default_factory=dict, description="samples, rejections, interventions, ...")


def _check_version(fmt: object, version: object, where: Path) -> None:
    if fmt != FORMAT:
        raise DatasetFormatError(f"{where}: not a pushlab push dataset (format {fmt!r}, expected {FORMAT!r})")
    if version != VERSION:
        raise DatasetFormatError(f"{where}: push dataset format version {version!r}; this pushlab reads {VERSION}")


def write_card(folder: Path, card: DatasetCard) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / CARD_FILE
    _atomic_write(path, (card.model_dump_json(indent=2) + "\n").encode())
    return path


def read_card(folder: Path) -> DatasetCard:
    path = folder / CARD_FILE
    raw = read_json_object(path, DatasetFormatError, "not a push dataset folder")
    _check_version(raw.get("format"), raw.get("version"), path)
    try:
        return DatasetCard.model_validate(raw)
    except ValidationError as exc:
        raise DatasetFormatError(f"{path}: {validation_problem(exc)}") from None


#: nested parts of a sample and the column prefix of their fields
_NESTED: dict[str, tuple[type[BaseModel], str]] = {
    "push": (PushSpec, ""),
    "start_pose": (SE2Pose, "start_"),
    "result_pose": (SE2Pose, "result_"),
}


def sample_row(sample: PushSample) -> dict[str, object]:
    data = sample.model_dump()
    row: dict[str, object] = {k: v for k, v in data.items() if k not in _NESTED}
    for part, (_, prefix) in _NESTED.items():
        row.update({prefix + k: v for k, v in data[part].items()})
    row["snapshot_files"] = list(sample.snapshot_files)
    return row


def row_sample(row: dict[str, Any]) -> PushSample:
    data = {k: v for k, v in row.items() if k in PushSample.model_fields and k not in _NESTED}
    for part, (model, prefix) in _NESTED.items():
        data[part] = model.model_validate({k: row[prefix + k] for k in model.model_fields})
    data["snapshot_files"] = tuple(row["snapshot_files"])
    return PushSample.model_validate(data)


def part_files(folder: Path) -> list[Path]:
    samples = folder / SAMPLES_DIR
    if not samples.is_dir():
        return []
    return sorted(p for p in samples.iterdir() if _PART.match(p.name))


def journal_files(folder: Path) -> list[Path]:
    samples = folder / SAMPLES_DIR
    if not samples.is_dir():
        return []
    return sorted(p for p in samples.iterdir() if _JOURNAL.match(p.name))


def journal_file(folder: Path, writer: str) -> Path:
    """Where `writer`'s journal lives (it exists only while the writer has rows not yet in a part, or is open)."""
    return folder / SAMPLES_DIR / f"journal-{_check_writer(writer)}.jsonl"


def stop_note_file(folder: Path, writer: str) -> Path:
    """Where `writer` says it ended before its quota, and why (one line of text; absent: it did not)."""
    return folder / SAMPLES_DIR / f"stopped-{_check_writer(writer)}.txt"


def write_stop_note(folder: Path, writer: str, reason: str) -> Path:
    """`writer` ended before its quota (e.g. the learner's stopping rule): say so beside its parts, atomically."""
    path = stop_note_file(folder, writer)
    _atomic_write(path, reason.replace("\n", " ").encode() + b"\n")
    return path


def read_stop_note(folder: Path, writer: str) -> str | None:
    path = stop_note_file(folder, writer)
    try:
        return path.read_text(errors="replace").strip()
    except FileNotFoundError:
        return None


def _check_writer(writer: str) -> str:
    if not WRITER_NAME.match(writer):
        raise ValueError(f"writer name {writer!r}: lower-case letters, digits and _ only")
    return writer


def _next_part(folder: Path, writer: str) -> Path:
    numbers = [int(m.group(2)) for p in part_files(folder) if (m := _PART.match(p.name)) and m.group(1) == writer]
    return folder / SAMPLES_DIR / f"part-{writer}-{max(numbers, default=-1) + 1:06d}.parquet"


def append_samples(folder: Path, samples: list[PushSample], writer: str = "main") -> Path | None:
    """Write `samples` as `writer`'s next part (atomically); None if there is nothing to write."""
    if not samples:
        return None
    path = _next_part(folder, _check_writer(writer))
    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist([sample_row(s) for s in samples], schema=SCHEMA)
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(table, tmp)
    _fsync_and_rename(tmp, path)
    return path


def read_journal(path: Path) -> list[PushSample]:
    """The complete lines of a journal; a torn last line (a crash while writing it) is not a sample."""
    samples = []
    try:
        lines = path.read_bytes().split(b"\n")
    except OSError as exc:
        raise DatasetFormatError(f"{path}: cannot read this journal: {exc}") from None
    for number, line in enumerate(lines[:-1], 1):  # the piece after the last newline was never finished
        try:
            samples.append(PushSample.model_validate_json(line))
        except ValidationError as exc:
            raise DatasetFormatError(f"{path}: line {number}: {validation_problem(exc)}") from None
    return samples


class DatasetWriter:
    """Appends samples of one writer (one robot) to a dataset, crash-safely (see the module docstring). Opening
    it again after a crash recovers the journal: samples already in a part are dropped, the rest kept."""

    def __init__(self, folder: Path, writer: str, part_size: int = 50) -> None:
        if part_size < 1:
            raise ValueError(f"part_size must be at least 1, got {part_size}")
        self.folder, self.writer, self.part_size = folder, _check_writer(writer), part_size
        self.journal_path = journal_file(folder, writer)
        self.journal_path.parent.mkdir(parents=True, exist_ok=True)
        (folder / SNAPSHOTS_DIR).mkdir(parents=True, exist_ok=True)
        in_parts = (
            set(read_table(folder, journals=False).column("sample_id").to_pylist()) if part_files(folder) else set()
        )
        pending = read_journal(self.journal_path) if self.journal_path.exists() else []
        self._pending = [s for s in pending if s.sample_id not in in_parts]
        self.parts_written = 0  # by this writer since it opened
        self.sample_ids = in_parts | {s.sample_id for s in self._pending}
        self._rewrite_journal()  # drops a torn line and rows that reached a part
        self._journal = open(self.journal_path, "ab")  # noqa: SIM115 (held open for the writer's life)

    def _rewrite_journal(self) -> None:
        data = b"".join(s.model_dump_json().encode() + b"\n" for s in self._pending)
        _atomic_write(self.journal_path, data)

    def write_snapshot(self, sample_id: str, moment: str, data: bytes, suffix: str) -> str:
        """Store one snapshot image (atomically); returns its path relative to the dataset folder."""
        name = f"{SNAPSHOTS_DIR}/{sample_id}_{moment}.{suffix}"
        path = self.folder / name
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)  # the directory entry reaches disk with the journal's next fsync of its folder
        return name

    def add(self, sample: PushSample) -> None:
        """Write one sample: on disk when this returns. A sample id already written is refused."""
        if sample.sample_id in self.sample_ids:
            raise ValueError(f"sample {sample.sample_id} is already in {self.folder}")
        self._journal.write(sample.model_dump_json().encode() + b"\n")
        self._journal.flush()
        os.fsync(self._journal.fileno())
        self._pending.append(sample)
        self.sample_ids.add(sample.sample_id)
        if len(self._pending) >= self.part_size:
            self.flush_part()

    def flush_part(self) -> Path | None:
        """Move the journal's samples into a part now (also done every `part_size` samples and on close)."""
        if not self._pending:
            return None
        path = append_samples(self.folder, self._pending, self.writer)
        self.parts_written += 1
        self._pending = []
        self._journal.close()
        self._rewrite_journal()
        self._journal = open(self.journal_path, "ab")  # noqa: SIM115
        return path

    def close(self) -> None:
        self.flush_part()
        self._journal.close()
        if self.journal_path.exists() and self.journal_path.stat().st_size == 0:
            self.journal_path.unlink()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_table(folder: Path, journals: bool = True) -> pa.Table:
    """Every sample of the dataset as one Arrow table (the card and each part checked), with the rows of the
    writers' journals that are not in a part yet unless `journals` is False."""
    read_card(folder)
    tables = []
    for path in part_files(folder):
        try:
            meta = pq.read_schema(path).metadata or {}
            _check_version(meta.get(b"format", b"").decode(), int(meta.get(b"version", b"-1").decode() or -1), path)
            tables.append(pq.read_table(path, schema=SCHEMA))
        except DatasetFormatError:
            raise
        except (pa.ArrowException, OSError, ValueError) as exc:
            raise DatasetFormatError(f"{path}: cannot read this part: {exc}") from None
    table = pa.concat_tables(tables) if tables else SCHEMA.empty_table()
    if journals:
        known = set(table.column("sample_id").to_pylist())
        extra = [s for path in journal_files(folder) for s in read_journal(path) if s.sample_id not in known]
        if extra:
            table = pa.concat_tables([table, pa.Table.from_pylist([sample_row(s) for s in extra], schema=SCHEMA)])
    return table


def read_samples(folder: Path) -> list[PushSample]:
    try:
        return [row_sample(r) for r in read_table(folder).to_pylist()]
    except ValidationError as exc:
        raise DatasetFormatError(f"{folder}: a sample is invalid: {validation_problem(exc)}") from None


def sample_counts(table: pa.Table) -> dict[str, int]:
    """What a dataset's card counts, from its rows: samples, per zone, per robot, rejections, interventions,
    localisation retries."""
    counts = {"samples": table.num_rows}
    for column, prefix in (("zone", "zone_"), ("robot", "robot_")):
        for value in table.column(column).to_pylist():
            counts[prefix + value] = counts.get(prefix + value, 0) + 1
    for column in ("rejections_count", "interventions_count", "localize_retries_count"):
        counts[column.removesuffix("_count")] = int(sum(table.column(column).to_pylist()))
    return counts


def refresh_card_counts(folder: Path) -> dict[str, int]:
    """Recount the card's counts from the rows (parts and journals) and write the card again; the counts."""
    counts = sample_counts(read_table(folder))
    write_card(folder, read_card(folder).model_copy(update={"counts": counts}))
    return counts


def content_hash(table: pa.Table) -> str:
    """sha256 of the rows in sample-id order: names the data a model was trained on, whatever the part layout."""
    digest = hashlib.sha256()
    for row in sorted(table.to_pylist(), key=lambda r: r["sample_id"]):
        digest.update(json.dumps(row, sort_keys=True, separators=(",", ":")).encode())
    return digest.hexdigest()


def _fsync_and_rename(tmp: Path, path: Path) -> None:
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    _fsync_and_rename(tmp, path)
