"""The push-model artifact on disk: what the learner writes and the planner loads, defined once here so the
planner never imports the learner (nor torch). One folder per model:

    <model>/model.json    format + version, what it predicts from what (the thesis 3.3.1 features), the
                          normalisation, the predictor's structure, the data it was trained on (name, hash, rows),
                          its metrics and how it was trained
    <model>/weights.npz   the predictor's arrays, named in model.json

Two kinds of predictor:
- "mlp": a set of heads, each a small MLP (a linear model is an MLP without hidden layers) that maps the
  normalised inputs to some of the normalised outputs: thesis B0 is three heads (linear x, linear y, an MLP for
  yaw); N1, N2 and the searched networks are one head;
- "limit_surface": the analytic quasi-static model of `protocols/limit_surface.py` with its fitted parameters
  (no weights: weights.npz holds no arrays);
- "hybrid": the analytic model plus heads that predict what it gets wrong (its residual), learned from data.
`ModelArtifact.predict` runs either with numpy. Version 2 added the kind (version 1 knew only heads).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from protocols.json_files import read_json_object, validation_problem
from protocols.limit_surface import predict_transforms

FORMAT = "pushlab.model_artifact"
VERSION = 2
MANIFEST_FILE = "model.json"
WEIGHTS_FILE = "weights.npz"
#: thesis 3.3.1: X = (x_A, y_A, alpha, beta, d), Y = (x_T, y_T, gamma_T): the transform P -> P' in P's frame
THESIS_INPUTS = ("approach_x_m", "approach_y_m", "approach_normal_rad", "push_angle_rad", "distance_m")
THESIS_OUTPUTS = ("x_t_m", "y_t_m", "yaw_t_rad")

Activation = Literal["linear", "relu", "tanh", "sigmoid", "elu"]
Vec = NDArray[np.float64]


class ArtifactFormatError(ValueError):
    """A model folder that is not a pushlab model artifact of a version this code reads, or is inconsistent."""


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Normalisation(_Spec):
    """Per-feature scaling: min-max to [0, 1] (thesis 3.3.3) or z-score; `a`/`b` are min/max or mean/std."""

    kind: Literal["minmax", "zscore"] = "minmax"
    inputs_a: tuple[float, ...]
    inputs_b: tuple[float, ...]
    outputs_a: tuple[float, ...]
    outputs_b: tuple[float, ...]

    def _scale(self, a: tuple[float, ...], b: tuple[float, ...]) -> tuple[Vec, Vec]:
        lo, hi = np.array(a), np.array(b)
        span = (hi - lo) if self.kind == "minmax" else hi
        return lo, np.where(np.abs(span) > 1e-12, span, 1.0)

    def input_scaling(self) -> tuple[Vec, Vec]:
        """(offset, span) of the inputs: normalised = (x - offset) / span."""
        return self._scale(self.inputs_a, self.inputs_b)

    def output_scaling(self) -> tuple[Vec, Vec]:
        """(offset, span) of the outputs: physical = normalised * span + offset."""
        return self._scale(self.outputs_a, self.outputs_b)

    def normalise_inputs(self, x: Vec) -> Vec:
        offset, span = self.input_scaling()
        return (x - offset) / span

    def denormalise_outputs(self, y: Vec) -> Vec:
        offset, span = self.output_scaling()
        return y * span + offset


class Layer(_Spec):
    weight: str = Field(description="name of the (in, out) array in weights.npz")
    bias: str
    activation: Activation = "linear"


class Head(_Spec):
    outputs: tuple[str, ...] = Field(min_length=1, description="which outputs this head predicts, in order")
    layers: tuple[Layer, ...] = Field(min_length=1)


class LimitSurfaceSpec(_Spec):
    """The analytic model's parameters (protocols/limit_surface.py): the box footprint and the two fitted ones."""

    length_m: float = Field(gt=0, le=2)
    width_m: float = Field(gt=0, le=2)
    c_m: float = Field(gt=0, le=2, description="m_max / f_max of the support's limit surface")
    pusher_friction: float = Field(ge=0, le=5, description="pusher-box friction coefficient")
    steps_count: int = Field(default=40, ge=1, le=10_000, description="integration steps per push")


class DataRef(_Spec):
    datasets: tuple[str, ...]
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    rows: int = Field(ge=0)


class Manifest(_Spec):
    format: str = FORMAT
    version: int = VERSION
    model_id: str = Field(min_length=1)
    architecture: str = Field(min_length=1, description="B0, N1, N2, searched, analytic, ...")
    kind: Literal["mlp", "limit_surface", "hybrid"] = "mlp"
    created_ns: int = Field(ge=0)
    inputs: tuple[str, ...] = THESIS_INPUTS
    outputs: tuple[str, ...] = THESIS_OUTPUTS
    normalisation: Normalisation | None = None
    heads: tuple[Head, ...] = ()
    limit_surface: LimitSurfaceSpec | None = None
    data: DataRef
    metrics: dict[str, float] = Field(default_factory=dict)
    training: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _consistent(self) -> Manifest:
        if self.kind in ("limit_surface", "hybrid") and (self.inputs, self.outputs) != (THESIS_INPUTS, THESIS_OUTPUTS):
            raise ValueError(f"a {self.kind} model maps the thesis inputs to the thesis outputs")
        if self.kind == "limit_surface":
            if self.limit_surface is None or self.heads:
                raise ValueError("a limit_surface model has its parameters and no heads")
            return self
        if self.kind == "hybrid" and self.limit_surface is None:
            raise ValueError("a hybrid model has limit_surface parameters, heads and a normalisation")
        if not self.heads or self.normalisation is None or (self.kind == "mlp" and self.limit_surface is not None):
            raise ValueError(f"an {self.kind} model has heads and a normalisation (and no limit_surface parameters)")
        covered = [o for h in self.heads for o in h.outputs]
        if sorted(covered) != sorted(self.outputs) or len(set(covered)) != len(covered):
            raise ValueError(f"the heads must predict each output once: {covered} vs {list(self.outputs)}")
        n_in, n_out = len(self.inputs), len(self.outputs)
        n = self.normalisation
        if (len(n.inputs_a), len(n.inputs_b), len(n.outputs_a), len(n.outputs_b)) != (n_in, n_in, n_out, n_out):
            raise ValueError("the normalisation must have one value per input and per output")
        return self


_ACTIVATIONS: dict[str, Callable[[Vec], Vec]] = {
    "linear": lambda v: v,
    "relu": lambda v: np.maximum(v, 0.0),
    "tanh": np.tanh,
    "sigmoid": lambda v: 1.0 / (1.0 + np.exp(-v)),
    "elu": lambda v: np.where(v > 0, v, np.expm1(np.minimum(v, 0.0))),
}


class ModelArtifact:
    """A loaded model: its manifest and weights; `predict` maps (n, inputs) to (n, outputs) in physical units."""

    def __init__(self, manifest: Manifest, weights: dict[str, Vec], source: Path | None = None) -> None:
        self.manifest, self.weights, self.source = manifest, weights, source
        where = source or manifest.model_id
        for head in manifest.heads:
            width = len(manifest.inputs)
            for layer in head.layers:
                for name in (layer.weight, layer.bias):
                    if name not in weights:
                        raise ArtifactFormatError(f"{where}: weights.npz has no array {name!r}")
                w, b = weights[layer.weight], weights[layer.bias]
                if w.ndim != 2 or w.shape[0] != width or b.shape != (w.shape[1],):
                    raise ArtifactFormatError(
                        f"{where}: layer {layer.weight!r} is {w.shape} with bias {b.shape}; expected ({width}, n), (n,)"
                    )
                width = w.shape[1]
            if width != len(head.outputs):
                raise ArtifactFormatError(f"{where}: a head ends with {width} values for outputs {head.outputs}")

    def predict(self, inputs: Vec) -> Vec:
        m = self.manifest
        analytic = self.analytic_part(inputs)
        if m.kind == "limit_surface":
            assert analytic is not None
            return analytic
        out = self._heads_predict(inputs)
        return out if analytic is None else analytic + out

    def analytic_part(self, inputs: Vec) -> Vec | None:
        ls = self.manifest.limit_surface
        if ls is None:
            return None
        return predict_transforms(inputs, ls.length_m, ls.width_m, ls.c_m, ls.pusher_friction, ls.steps_count)

    def _heads_predict(self, inputs: Vec) -> Vec:
        m = self.manifest
        assert m.normalisation is not None
        x = m.normalisation.normalise_inputs(np.atleast_2d(np.asarray(inputs, dtype=float)))
        out = np.empty((x.shape[0], len(m.outputs)))
        for head in m.heads:
            h = x
            for layer in head.layers:
                h = _ACTIVATIONS[layer.activation](h @ self.weights[layer.weight] + self.weights[layer.bias])
            for j, name in enumerate(head.outputs):
                out[:, m.outputs.index(name)] = h[:, j]
        return m.normalisation.denormalise_outputs(out)

    def folded_heads(self) -> list[tuple[list[str], list[tuple[Vec, Vec, Activation]]]]:
        """The heads with the normalisation folded into their first and (linear) last layers: (output indices,
        [(W, b, activation)]) that map physical inputs to physical outputs with nothing else to do. Exact: input
        scaling is affine before the first matmul; output scaling is affine after a linear last layer."""
        m = self.manifest
        if m.normalisation is None:
            raise ValueError(f"{m.model_id}: a {m.kind} model has no layers to fold")
        offset, span = m.normalisation.input_scaling()
        out_offset, out_span = m.normalisation.output_scaling()
        folded = []
        for head in m.heads:
            layers = [
                (self.weights[ly.weight].copy(), self.weights[ly.bias].copy(), ly.activation) for ly in head.layers
            ]
            w, b, act = layers[0]
            layers[0] = (w / span[:, None], b - (offset / span) @ w, act)
            idx = [m.outputs.index(o) for o in head.outputs]
            w, b, act = layers[-1]
            if act != "linear":
                raise ValueError(f"{m.model_id}: a head ending in {act} cannot take the output scaling")
            layers[-1] = (w * out_span[idx], b * out_span[idx] + out_offset[idx], act)
            folded.append((list(head.outputs), layers))
        return folded


def write_artifact(folder: Path, manifest: Manifest, weights: dict[str, Vec]) -> Path:
    """Write the model (checked first) into `folder`; the manifest is written last, so a folder with a manifest
    holds a complete model."""
    ModelArtifact(manifest, weights)
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=folder, suffix=".npz", delete=False) as f:
        np.savez(f, **weights)  # type: ignore[arg-type]
    os.replace(f.name, folder / WEIGHTS_FILE)
    tmp = folder / (MANIFEST_FILE + ".tmp")
    tmp.write_text(manifest.model_dump_json(indent=2) + "\n")
    os.replace(tmp, folder / MANIFEST_FILE)
    return folder


def load_artifact(folder: Path) -> ModelArtifact:
    path = folder / MANIFEST_FILE
    raw = read_json_object(path, ArtifactFormatError, "not a model artifact (or not written completely)")
    if raw.get("format") != FORMAT:
        raise ArtifactFormatError(f"{path}: not a pushlab model artifact (format {raw.get('format')!r})")
    if raw.get("version") != VERSION:
        raise ArtifactFormatError(
            f"{path}: model artifact format version {raw.get('version')!r}; this pushlab reads {VERSION}"
        )
    try:
        manifest = Manifest.model_validate(raw)
    except ValidationError as exc:
        raise ArtifactFormatError(f"{path}: {validation_problem(exc)}") from None
    try:
        with np.load(folder / WEIGHTS_FILE, allow_pickle=False) as npz:
            weights = {k: np.asarray(npz[k], dtype=float) for k in npz.files}
    except (OSError, ValueError) as exc:
        raise ArtifactFormatError(f"{folder / WEIGHTS_FILE}: cannot read the weights: {exc}") from None
    return ModelArtifact(manifest, weights, folder)
