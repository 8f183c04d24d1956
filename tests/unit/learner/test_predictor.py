"""The planner's predictor (protocols/push_predictor.py): the folded, float32 forward pass equals the artifact's
reference predict; the cache answers repeated pushes; bad input is refused."""

import numpy as np
import pytest

from protocols import model_artifact as ma
from protocols.push_predictor import PushPredictor


def _norm(rng: np.random.Generator) -> ma.Normalisation:
    lo = rng.uniform(-1, 0, 5)
    out_lo = rng.uniform(-0.05, 0, 3)
    return ma.Normalisation(
        inputs_a=tuple(lo), inputs_b=tuple(lo + rng.uniform(0.5, 2, 5)), outputs_a=tuple(out_lo),
        outputs_b=tuple(out_lo + rng.uniform(0.01, 0.1, 3)),
    )  # fmt: skip


def _one_head(rng: np.random.Generator, input_activation: bool) -> ma.ModelArtifact:
    sizes, weights, layers = (5, 16, 8, 3), {}, []
    if input_activation:
        weights["in.w"], weights["in.b"] = np.eye(5), np.zeros(5)
        layers.append(ma.Layer(weight="in.w", bias="in.b", activation="tanh"))
    for i in range(3):
        weights[f"w{i}"], weights[f"b{i}"] = rng.normal(size=(sizes[i], sizes[i + 1])), rng.normal(size=sizes[i + 1])
        layers.append(ma.Layer(weight=f"w{i}", bias=f"b{i}", activation="relu" if i < 2 else "linear"))
    manifest = ma.Manifest(
        model_id="t", architecture="N", created_ns=0, normalisation=_norm(rng),
        heads=(ma.Head(outputs=ma.THESIS_OUTPUTS, layers=tuple(layers)),),
        data=ma.DataRef(datasets=("d",), sha256="0" * 64, rows=1),
    )  # fmt: skip
    return ma.ModelArtifact(manifest, weights)


def _three_heads(rng: np.random.Generator) -> ma.ModelArtifact:
    weights = {"x.w": rng.normal(size=(5, 1)), "x.b": rng.normal(size=1), "y.w": rng.normal(size=(5, 1)),
               "y.b": rng.normal(size=1), "r.w0": rng.normal(size=(5, 7)), "r.b0": rng.normal(size=7),
               "r.w1": rng.normal(size=(7, 1)), "r.b1": rng.normal(size=1)}  # fmt: skip
    heads = (
        ma.Head(outputs=("y_t_m",), layers=(ma.Layer(weight="y.w", bias="y.b"),)),  # out of order on purpose
        ma.Head(outputs=("x_t_m",), layers=(ma.Layer(weight="x.w", bias="x.b"),)),
        ma.Head(outputs=("yaw_t_rad",), layers=(ma.Layer(weight="r.w0", bias="r.b0", activation="relu"),
                                                ma.Layer(weight="r.w1", bias="r.b1"))),
    )  # fmt: skip
    manifest = ma.Manifest(
        model_id="b0", architecture="B0", created_ns=0, normalisation=_norm(rng), heads=heads,
        data=ma.DataRef(datasets=("d",), sha256="0" * 64, rows=1),
    )  # fmt: skip
    return ma.ModelArtifact(manifest, weights)


@pytest.mark.parametrize("kind", ["one head", "one head, tanh input", "three heads"])
def test_the_fast_predictor_equals_the_reference_forward_pass(kind: str) -> None:
    rng = np.random.default_rng(4)
    artifact = _three_heads(rng) if kind == "three heads" else _one_head(rng, "tanh" in kind)
    x = rng.uniform(-1, 1, (200, 5))
    reference = artifact.predict(x)
    fast = PushPredictor(artifact).predict(x)
    assert np.abs(fast - reference).max() <= 1e-5 * max(1.0, float(np.abs(reference).max()))


def test_repeated_pushes_come_from_the_cache() -> None:
    predictor = PushPredictor(_one_head(np.random.default_rng(1), False), cache_size=2)
    a, b, c = (0.1, 0.0, 1.0, 0.2, 0.02), (0.0, 0.1, 1.0, 0.2, 0.02), (0.0, 0.0, 1.0, 0.2, 0.02)
    first = predictor.predict_one(a)
    assert predictor.predict_one(a) == first and (predictor.cache_hits, predictor.cache_misses) == (1, 1)
    predictor.predict_one(b)
    predictor.predict_one(c)  # evicts a (least recently used)
    predictor.predict_one(a)
    assert predictor.cache_misses == 4


def test_bad_input_is_refused() -> None:
    predictor = PushPredictor(_one_head(np.random.default_rng(1), False))
    with pytest.raises(ValueError, match="NaN"):
        predictor.predict(np.array([[0.0, 0.0, float("nan"), 0.0, 0.01]]))
    with pytest.raises(ValueError, match=r"\(n, 5\)"):
        predictor.predict(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="is 5 numbers"):
        predictor.predict_one((0.0, 1.0))
    with pytest.raises(ValueError, match="cache size"):
        PushPredictor(_one_head(np.random.default_rng(1), False), cache_size=-1)


def test_a_limit_surface_artifact_predicts_through_the_predictor() -> None:
    manifest = ma.Manifest(
        model_id="ls", architecture="analytic", kind="limit_surface", created_ns=0,
        limit_surface=ma.LimitSurfaceSpec(length_m=0.23, width_m=0.162, c_m=0.1, pusher_friction=0.3),
        data=ma.DataRef(datasets=("d",), sha256="0" * 64, rows=1),
    )  # fmt: skip
    predictor = PushPredictor(ma.ModelArtifact(manifest, {}))
    assert predictor.predict_one((0.0, -0.081, np.pi / 2, 0.0, 0.02)) == pytest.approx((0.0, 0.02, 0.0), abs=1e-9)


def test_a_hybrid_adds_its_learned_residual_to_the_analytic_model() -> None:
    ls = ma.LimitSurfaceSpec(length_m=0.23, width_m=0.162, c_m=0.1, pusher_friction=0.3)
    rng = np.random.default_rng(2)
    weights = {"fix.w": rng.normal(0, 0.001, (5, 3)), "fix.b": np.array([0.001, -0.002, 0.003])}
    manifest = ma.Manifest(
        model_id="h", architecture="hybrid", kind="hybrid", created_ns=0, limit_surface=ls,
        normalisation=_norm(rng).model_copy(update={"outputs_a": (0.0,) * 3, "outputs_b": (1.0,) * 3}),
        heads=(ma.Head(outputs=ma.THESIS_OUTPUTS, layers=(ma.Layer(weight="fix.w", bias="fix.b"),)),),
        data=ma.DataRef(datasets=("d",), sha256="0" * 64, rows=1),
    )  # fmt: skip
    hybrid = ma.ModelArtifact(manifest, weights)
    pure = ma.ModelArtifact(
        manifest.model_copy(update={"kind": "limit_surface", "heads": (), "normalisation": None}), {}
    )
    x = np.array([[0.05, -0.081, np.pi / 2, 0.2, 0.02], [0.115, 0.0, np.pi, -0.3, 0.01]])
    x_norm = manifest.normalisation.normalise_inputs(x)  # type: ignore[union-attr]
    expected = pure.predict(x) + x_norm @ weights["fix.w"] + weights["fix.b"]
    assert hybrid.predict(x) == pytest.approx(expected, abs=1e-12)
    assert PushPredictor(hybrid).predict(x) == pytest.approx(expected, abs=1e-6)
    with pytest.raises(ValueError, match="a hybrid model has limit_surface parameters"):
        ma.Manifest.model_validate({**manifest.model_dump(), "limit_surface": None})
