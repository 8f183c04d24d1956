"""The crash-safe dataset writer: a sample is on disk when `add` returns; a torn journal line or a crash between
writing a part and emptying the journal neither loses nor duplicates a sample; pandas reads the parts alone."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from protocols import push_dataset as ds
from tests.contract.test_file_formats import _samples


def _card(folder) -> None:
    ds.write_card(folder, ds.DatasetCard(name="d1", protocol=2, object_variant="A", created_ns=1))


def test_samples_are_readable_as_soon_as_added_and_parts_hold_them_all_after_close(tmp_path):
    folder = tmp_path / "d1"
    _card(folder)
    samples = _samples(7, np.random.default_rng(0))
    writer = ds.DatasetWriter(folder, "r0", part_size=3)
    for i, s in enumerate(samples):
        writer.add(s)
        assert [x.sample_id for x in ds.read_samples(folder)] == [x.sample_id for x in samples[: i + 1]]
    assert len(ds.part_files(folder)) == 2  # 6 in parts, 1 in the journal
    writer.close()
    assert not ds.journal_files(folder)
    frame = pd.read_parquet(folder / ds.SAMPLES_DIR)  # without pushlab
    assert sorted(frame["sample_id"]) == [s.sample_id for s in samples]
    assert ds.read_samples(folder) == samples


def test_a_torn_last_journal_line_is_not_a_sample_and_the_writer_goes_on(tmp_path):
    folder = tmp_path / "d1"
    _card(folder)
    samples = _samples(4, np.random.default_rng(1))
    writer = ds.DatasetWriter(folder, "r0", part_size=10)
    for s in samples[:2]:
        writer.add(s)
    with open(writer.journal_path, "ab") as f:  # a kill while the third line was being written
        f.write(samples[2].model_dump_json().encode()[:37])
    assert [s.sample_id for s in ds.read_samples(folder)] == [s.sample_id for s in samples[:2]]
    again = ds.DatasetWriter(folder, "r0", part_size=10)
    again.add(samples[2])
    again.add(samples[3])
    again.close()
    assert ds.read_samples(folder) == samples


def test_a_crash_after_the_part_but_before_the_journal_was_emptied_duplicates_nothing(tmp_path):
    folder = tmp_path / "d1"
    _card(folder)
    samples = _samples(5, np.random.default_rng(2))
    writer = ds.DatasetWriter(folder, "r0", part_size=100)
    for s in samples:
        writer.add(s)
    ds.append_samples(folder, samples[:3], "r0")  # the part made it to disk, the journal still has all five
    assert len(ds.read_samples(folder)) == 5
    reopened = ds.DatasetWriter(folder, "r0", part_size=100)
    assert reopened.sample_ids == {s.sample_id for s in samples}
    with pytest.raises(ValueError, match="already in"):
        reopened.add(samples[4])
    reopened.close()
    assert sorted(s.sample_id for s in ds.read_samples(folder)) == sorted(s.sample_id for s in samples)


def test_two_writers_share_a_dataset(tmp_path):
    folder = tmp_path / "d1"
    _card(folder)
    a, b = _samples(6, np.random.default_rng(3))[:3], _samples(6, np.random.default_rng(3))[3:]
    with ds.DatasetWriter(folder, "r0", part_size=2) as w0, ds.DatasetWriter(folder, "r1", part_size=2) as w1:
        for x, y in zip(a, b, strict=True):
            w0.add(x)
            w1.add(y)
    assert {p.name.split("-")[1] for p in ds.part_files(folder)} == {"r0", "r1"}
    assert sorted(s.sample_id for s in ds.read_samples(folder)) == sorted(s.sample_id for s in a + b)


def test_a_corrupt_journal_line_names_the_file_and_line(tmp_path):
    folder = tmp_path / "d1"
    _card(folder)
    (folder / ds.SAMPLES_DIR).mkdir()
    (folder / ds.SAMPLES_DIR / "journal-r0.jsonl").write_bytes(b'{"sample_id": 3}\n')
    with pytest.raises(ds.DatasetFormatError, match=r"journal-r0\.jsonl: line 1"):
        ds.read_samples(folder)
    with pytest.raises(ValueError, match="writer name"):
        ds.DatasetWriter(folder, "R 0")
