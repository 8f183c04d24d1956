"""The file formats that cross services: a push dataset written by one side reads back the same on the other;
a model artifact predicts the same after a round trip; wrong formats, versions and broken files are clear errors."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from lab_config.cell import CellConfig
from protocols import model_artifact as ma
from protocols import push_dataset as ds
from protocols.messages import PushSample, SE2Pose
from protocols.push_geometry import sample_push

FOOTPRINT = CellConfig().box.footprint


def _samples(n: int, rng: np.random.Generator) -> list[PushSample]:
    return [
        PushSample(
            sample_id=f"s{i:04d}",
            dataset="d1",
            protocol=2,
            object_variant="A",
            zone="inner",
            push=sample_push(rng, FOOTPRINT, (0.005, 0.03)),
            start_pose=SE2Pose.of(*rng.uniform(-0.1, 0.1, 2), rng.uniform(-3, 3)),
            result_pose=SE2Pose.of(*rng.uniform(-0.1, 0.1, 2), rng.uniform(-3, 3)),
            snapshot_files=(f"snapshots/s{i:04d}_before.jpg",),
        )
        for i in range(n)
    ]


def test_a_dataset_round_trips_in_parts(tmp_path):
    rng = np.random.default_rng(0)
    folder = tmp_path / "d1"
    ds.write_card(
        folder, ds.DatasetCard(name="d1", protocol=2, object_variant="A", created_ns=1, counts={"samples": 5})
    )
    written = _samples(5, rng)
    ds.append_samples(folder, written[:3])
    ds.append_samples(folder, written[3:])
    assert [p.name for p in ds.part_files(folder)] == ["part-main-000000.parquet", "part-main-000001.parquet"]
    assert ds.read_samples(folder) == written
    assert ds.read_card(folder).counts == {"samples": 5}
    assert ds.append_samples(folder, []) is None
    # the hash names the data, not the way it was split into parts
    other = tmp_path / "d2"
    ds.write_card(other, ds.read_card(folder))
    ds.append_samples(other, written[::-1])
    assert ds.content_hash(ds.read_table(other)) == ds.content_hash(ds.read_table(folder))


def test_dataset_format_problems_name_the_file(tmp_path):
    folder = tmp_path / "d"
    with pytest.raises(ds.DatasetFormatError, match=r"no card\.json"):
        ds.read_samples(folder)
    folder.mkdir()
    (folder / "card.json").write_text(json.dumps({"format": ds.FORMAT, "version": 99}))
    with pytest.raises(ds.DatasetFormatError, match="version 99; this pushlab reads 2"):
        ds.read_card(folder)
    (folder / "card.json").write_text("{not json")
    with pytest.raises(ds.DatasetFormatError, match="cannot read it"):
        ds.read_card(folder)
    ds.write_card(folder, ds.DatasetCard(name="d", protocol=1, object_variant="A", created_ns=0))
    ds.append_samples(folder, _samples(2, np.random.default_rng(1)))
    part = ds.part_files(folder)[0]
    part.write_bytes(part.read_bytes()[:100])
    with pytest.raises(ds.DatasetFormatError, match=r"part-main-000000\.parquet: cannot read this part"):
        ds.read_table(folder)


def test_a_part_of_another_format_version_is_refused(tmp_path):
    folder = tmp_path / "d"
    ds.write_card(folder, ds.DatasetCard(name="d", protocol=1, object_variant="A", created_ns=0))
    part = ds.append_samples(folder, _samples(1, np.random.default_rng(2)))
    assert part is not None
    table = pq.read_table(part)
    pq.write_table(table.replace_schema_metadata({b"format": ds.FORMAT.encode(), b"version": b"7"}), part)
    with pytest.raises(ds.DatasetFormatError, match="version 7"):
        ds.read_table(folder)


def _b0_like(rng: np.random.Generator) -> tuple[ma.Manifest, dict[str, np.ndarray]]:
    """Three heads as thesis B0: linear x, linear y, a 1-hidden-layer MLP for yaw."""
    weights = {
        "x.w": rng.normal(size=(5, 1)), "x.b": rng.normal(size=1),
        "y.w": rng.normal(size=(5, 1)), "y.b": rng.normal(size=1),
        "yaw.w0": rng.normal(size=(5, 8)), "yaw.b0": rng.normal(size=8),
        "yaw.w1": rng.normal(size=(8, 1)), "yaw.b1": rng.normal(size=1),
    }  # fmt: skip
    manifest = ma.Manifest(
        model_id="b0-test",
        architecture="B0",
        created_ns=1,
        normalisation=ma.Normalisation(
            inputs_a=(-0.1, -0.1, -3.0, -0.5, 0.005),
            inputs_b=(0.1, 0.1, 3.0, 0.5, 0.03),
            outputs_a=(-0.03, -0.03, -0.3),
            outputs_b=(0.03, 0.03, 0.3),
        ),
        heads=(
            ma.Head(outputs=("x_t_m",), layers=(ma.Layer(weight="x.w", bias="x.b"),)),
            ma.Head(outputs=("y_t_m",), layers=(ma.Layer(weight="y.w", bias="y.b"),)),
            ma.Head(
                outputs=("yaw_t_rad",),
                layers=(
                    ma.Layer(weight="yaw.w0", bias="yaw.b0", activation="relu"),
                    ma.Layer(weight="yaw.w1", bias="yaw.b1"),
                ),
            ),
        ),
        data=ma.DataRef(datasets=("d1",), sha256="0" * 64, rows=10),
        metrics={"validation_se2": 0.01},
    )
    return manifest, weights


def test_a_model_artifact_predicts_the_same_after_a_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    manifest, weights = _b0_like(rng)
    x = rng.uniform(-0.1, 0.1, (7, 5))
    before = ma.ModelArtifact(manifest, weights).predict(x)
    loaded = ma.load_artifact(ma.write_artifact(tmp_path / "m", manifest, weights))
    assert loaded.manifest == manifest
    assert np.array_equal(loaded.predict(x), before)
    # x by hand: normalise, linear head, denormalise
    n = manifest.normalisation
    xn = (x - np.array(n.inputs_a)) / (np.array(n.inputs_b) - np.array(n.inputs_a))
    x_t = (xn @ weights["x.w"] + weights["x.b"])[:, 0] * 0.06 - 0.03
    assert before[:, 0] == pytest.approx(x_t)


def test_artifact_problems_are_clear(tmp_path):
    rng = np.random.default_rng(4)
    manifest, weights = _b0_like(rng)
    with pytest.raises(ma.ArtifactFormatError, match=r"no array 'yaw\.w1'"):
        ma.ModelArtifact(manifest, {k: v for k, v in weights.items() if k != "yaw.w1"})
    with pytest.raises(ma.ArtifactFormatError, match=r"layer 'x\.w' is"):
        ma.ModelArtifact(manifest, {**weights, "x.w": rng.normal(size=(4, 1))})
    with pytest.raises(ValueError, match="each output once"):
        ma.Manifest.model_validate({**manifest.model_dump(), "heads": manifest.model_dump()["heads"][:2]})
    folder = ma.write_artifact(tmp_path / "m", manifest, weights)
    raw = json.loads((folder / "model.json").read_text())
    (folder / "model.json").write_text(json.dumps({**raw, "version": 99}))
    with pytest.raises(ma.ArtifactFormatError, match="format version 99; this pushlab reads 2, 3, 4"):
        ma.load_artifact(folder)
    (folder / "model.json").unlink()
    with pytest.raises(ma.ArtifactFormatError, match="not a model artifact"):
        ma.load_artifact(folder)


def test_a_limit_surface_artifact_round_trips_and_its_kind_is_checked(tmp_path):
    spec = ma.LimitSurfaceSpec(length_m=0.23, width_m=0.162, c_m=0.1, pusher_friction=0.3, steps_count=30)
    manifest = ma.Manifest(
        model_id="analytic-1", architecture="analytic", kind="limit_surface", created_ns=1, limit_surface=spec,
        data=ma.DataRef(datasets=("d1",), sha256="0" * 64, rows=10),
    )  # fmt: skip
    x = np.array([[0.05, -0.081, np.pi / 2, 0.2, 0.02], [0.115, 0.0, np.pi, -0.3, 0.01]])
    before = ma.ModelArtifact(manifest, {}).predict(x)
    loaded = ma.load_artifact(ma.write_artifact(tmp_path / "ls", manifest, {}))
    assert loaded.manifest.limit_surface == spec
    assert np.array_equal(loaded.predict(x), before)
    with pytest.raises(ValueError, match="a limit_surface model has its parameters"):
        ma.Manifest.model_validate({**manifest.model_dump(), "limit_surface": None})
    with pytest.raises(ValueError, match="an mlp model has heads"):
        ma.Manifest.model_validate({**manifest.model_dump(), "kind": "mlp"})
    with pytest.raises(ValueError, match="c_m"):
        ma.LimitSurfaceSpec(length_m=0.23, width_m=0.162, c_m=float("nan"), pusher_friction=0.3)
