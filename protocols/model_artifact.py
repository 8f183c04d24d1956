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
- "hybrid": the analytic model plus heads that predict what it gets wrong (its residual), learned from data;
- "sparse_gp": Gaussian processes over inducing points (no heads; `protocols/model_uncertainty.py`).
`ModelArtifact.predict` runs each with numpy. Version 2 added the kind (version 1 knew only heads); version 3
the uncertainty (`protocols/model_uncertainty.py`: a covariance per push, from a constant, an ensemble's members,
a covariance head or the GP) and heads' `member` and `role`; version 4 the uncertainty's `tail_dof` (a
Student-t law around the mean). Version 2 and 3 artifacts still load (2: no uncertainty; 3: Gaussian).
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
from protocols.model_uncertainty import (
    CHOLESKY_OUTPUTS,
    UncertaintyError,
    UncertaintySpec,
    check_arrays,
    check_covariance,
    cholesky_covariance,
    ensemble_covariance,
    gp_predict,
)

FORMAT = "pushlab.model_artifact"
VERSION = 4
READABLE_VERSIONS = (2, 3, 4)
MANIFEST_FILE = "model.json"
WEIGHTS_FILE = "weights.npz"
#: thesis 3.3.1: X = (x_A, y_A, alpha, beta, d), Y = (x_T, y_T, gamma_T): the transform P -> P' in P's frame
THESIS_INPUTS = ("approach_x_m", "approach_y_m", "approach_normal_rad", "push_angle_rad", "distance_m")
THESIS_OUTPUTS = ("x_t_m", "y_t_m", "yaw_t_rad")
#: the box's place on the table at the push's start, an optional input after the thesis's (the table's friction and
#: the cell's set-up errors depend on it): x, y in the table frame and the yaw as its cosine and sine
POSE_INPUTS = ("start_x_m", "start_y_m", "start_cos_yaw", "start_sin_yaw")
#: the inputs a model may take: the thesis's, or the thesis's and the box's pose
INPUT_SETS = (THESIS_INPUTS, THESIS_INPUTS + POSE_INPUTS)


def pose_inputs(start_poses: Vec) -> Vec:
    """(n, 3) table-frame start poses (x m, y m, yaw rad) -> (n, 4) POSE_INPUTS columns."""
    p = np.atleast_2d(np.asarray(start_poses, dtype=float))
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"start poses must be (n, 3) rows of x, y, yaw; got {p.shape}")
    return np.column_stack([p[:, 0], p[:, 1], np.cos(p[:, 2]), np.sin(p[:, 2])])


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
    member: int = Field(default=0, ge=0, le=100, description="an ensemble's member (0: the model's own heads)")
    role: Literal["mean", "covariance"] = Field(default="mean", description="covariance: CHOLESKY_OUTPUTS")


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
    kind: Literal["mlp", "limit_surface", "hybrid", "sparse_gp"] = "mlp"
    created_ns: int = Field(ge=0)
    inputs: tuple[str, ...] = THESIS_INPUTS
    outputs: tuple[str, ...] = THESIS_OUTPUTS
    normalisation: Normalisation | None = None
    heads: tuple[Head, ...] = ()
    limit_surface: LimitSurfaceSpec | None = None
    data: DataRef
    metrics: dict[str, float] = Field(default_factory=dict)
    training: dict[str, Any] = Field(default_factory=dict)
    uncertainty: UncertaintySpec | None = Field(default=None, description="version 3+: how sure the model is")

    @property
    def takes_pose(self) -> bool:
        """Whether the model's inputs include the box's pose on the table (POSE_INPUTS)."""
        return self.inputs == INPUT_SETS[1]

    @model_validator(mode="after")
    def _consistent(self) -> Manifest:
        if self.inputs not in INPUT_SETS:
            raise ValueError(f"inputs must be the thesis's {list(THESIS_INPUTS)}, optionally then {list(POSE_INPUTS)}")
        if self.kind == "limit_surface" and (self.inputs, self.outputs) != (THESIS_INPUTS, THESIS_OUTPUTS):
            raise ValueError("a limit_surface model maps the thesis inputs to the thesis outputs (no pose)")
        if self.kind == "hybrid" and self.outputs != THESIS_OUTPUTS:
            raise ValueError("a hybrid model maps its inputs to the thesis outputs")
        self._check_uncertainty()
        if self.kind == "limit_surface":
            if self.limit_surface is None or self.heads:
                raise ValueError("a limit_surface model has its parameters and no heads")
            return self
        if self.kind == "hybrid" and self.limit_surface is None:
            raise ValueError("a hybrid model has limit_surface parameters, heads and a normalisation")
        if self.kind == "sparse_gp":
            if self.heads or self.limit_surface is not None or self.normalisation is None:
                raise ValueError("a sparse_gp model has its GP and a normalisation, no heads or limit_surface")
        elif not self.heads or self.normalisation is None or (self.kind == "mlp" and self.limit_surface is not None):
            raise ValueError(f"an {self.kind} model has heads and a normalisation (and no limit_surface parameters)")
        n_in, n_out = len(self.inputs), len(self.outputs)
        n = self.normalisation
        assert n is not None
        if (len(n.inputs_a), len(n.inputs_b), len(n.outputs_a), len(n.outputs_b)) != (n_in, n_in, n_out, n_out):
            raise ValueError("the normalisation must have one value per input and per output")
        if self.kind == "sparse_gp":
            return self
        members = 1 + (self.uncertainty.members_count if self.uncertainty else 0)
        for member in range(members):
            covered = [o for h in self.heads if h.role == "mean" and h.member == member for o in h.outputs]
            if sorted(covered) != sorted(self.outputs) or len(set(covered)) != len(covered):
                raise ValueError(
                    f"the heads of member {member} must predict each output once: {covered} vs {list(self.outputs)}"
                )
        stray = [h.member for h in self.heads if h.member >= members]
        if stray:
            raise ValueError(f"heads of ensemble member(s) {sorted(set(stray))} but members_count is {members - 1}")
        covariance = [h for h in self.heads if h.role == "covariance"]
        wanted = 1 if self.uncertainty is not None and self.uncertainty.kind == "heteroscedastic" else 0
        if len(covariance) != wanted or any(h.outputs != CHOLESKY_OUTPUTS for h in covariance):
            raise ValueError(f"a heteroscedastic model has one covariance head {CHOLESKY_OUTPUTS}; others none")
        return self

    def _check_uncertainty(self) -> None:
        u = self.uncertainty
        if self.kind == "sparse_gp" and (u is None or u.kind != "sparse_gp"):
            raise ValueError("a sparse_gp model needs its uncertainty block of kind sparse_gp")
        if u is None:
            return
        if self.outputs != THESIS_OUTPUTS:
            raise ValueError("a model with uncertainty predicts the thesis outputs (a 3 x 3 covariance)")
        if u.kind in ("constant", "ensemble") and u.noise_covariance is None:
            raise ValueError(f"a {u.kind} uncertainty has a noise_covariance")
        if (u.kind == "ensemble") != (u.members_count > 0):
            raise ValueError("an ensemble has members (members_count > 0) and nothing else does")
        if u.kind == "sparse_gp":
            if self.kind != "sparse_gp" or u.gp is None:
                raise ValueError("a sparse_gp uncertainty belongs to a sparse_gp model with its GP spec")
            covered = sorted(g.output for g in u.gp.outputs)
            if covered != sorted(self.outputs):
                raise ValueError(f"the GP must model each output once: {covered} vs {list(self.outputs)}")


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
        if manifest.uncertainty is not None:
            try:
                check_arrays(manifest.uncertainty, weights, len(manifest.inputs), where)
            except UncertaintyError as exc:
                raise ArtifactFormatError(str(exc)) from None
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

    @property
    def has_uncertainty(self) -> bool:
        return self.manifest.uncertainty is not None

    @property
    def tail_dof(self) -> float | None:
        """Degrees of freedom of the Student-t law around the mean; None: Gaussian (or no uncertainty)."""
        u = self.manifest.uncertainty
        return None if u is None else u.tail_dof

    @property
    def members_count(self) -> int:
        """The point model's heads plus an ensemble's other members."""
        u = self.manifest.uncertainty
        return 1 + (u.members_count if u else 0)

    def predict(self, inputs: Vec) -> Vec:
        """The mean transform of each push: (n, inputs) -> (n, outputs), physical units."""
        m = self.manifest
        analytic = self.analytic_part(inputs)
        if m.kind == "limit_surface":
            assert analytic is not None
            return analytic
        if m.kind == "sparse_gp":
            return self._gp(inputs)[0]
        out = np.mean([self._heads_predict(inputs, k) for k in range(self.members_count)], axis=0)
        return out if analytic is None else analytic + out

    def predict_distribution(self, inputs: Vec) -> tuple[Vec, Vec]:
        """(n, 3) means and (n, 3, 3) covariances in physical units; UncertaintyError for a model without any."""
        mean, cov = self._distribution(inputs)
        u = self.manifest.uncertainty
        assert u is not None
        if u.covariance_scale != 1.0:
            cov = cov * u.covariance_scale
        if u.output_scales != (1.0, 1.0, 1.0):
            d = np.sqrt(np.array(u.output_scales))
            cov = cov * d[None, :, None] * d[None, None, :]
        return mean, cov

    def _distribution(self, inputs: Vec) -> tuple[Vec, Vec]:
        m, u = self.manifest, self.manifest.uncertainty
        if u is None:
            raise UncertaintyError(
                f"model {m.model_id} ({m.architecture}) has no uncertainty: train a probabilistic model "
                "(ensemble, hetero, GP) or attach a constant covariance"
            )
        if u.kind == "sparse_gp":
            mean, var = self._gp(inputs)
            corr = np.eye(3) if u.output_correlation is None else np.array(u.output_correlation)
            std = np.sqrt(var)
            return mean, std[:, :, None] * corr[None] * std[:, None, :]
        if u.kind == "ensemble":
            analytic = self.analytic_part(inputs)
            members = np.array([self._heads_predict(inputs, k) for k in range(self.members_count)])
            mean = members.mean(axis=0) + (0.0 if analytic is None else analytic)
            return mean, ensemble_covariance(members) + self.noise_covariance()
        mean = self.predict(inputs)
        if u.kind == "constant":
            return mean, np.broadcast_to(self.noise_covariance(), (len(mean), 3, 3)).copy()
        return mean, self.covariance_from_head(inputs)

    def noise_covariance(self) -> Vec:
        u = self.manifest.uncertainty
        return np.zeros((3, 3)) if u is None or u.noise_covariance is None else np.array(u.noise_covariance)

    def covariance_from_head(self, inputs: Vec) -> Vec:
        m = self.manifest
        assert m.normalisation is not None
        (head,) = [h for h in m.heads if h.role == "covariance"]
        x = m.normalisation.normalise_inputs(np.atleast_2d(np.asarray(inputs, dtype=float)))
        return cholesky_covariance(self._head_forward(head, x), m.normalisation.output_scaling()[1])

    def _gp(self, inputs: Vec) -> tuple[Vec, Vec]:
        m, u = self.manifest, self.manifest.uncertainty
        assert m.normalisation is not None and u is not None and u.gp is not None
        x = m.normalisation.normalise_inputs(np.atleast_2d(np.asarray(inputs, dtype=float)))
        mean, var = gp_predict(u.gp, self.weights, x, m.outputs)
        span = m.normalisation.output_scaling()[1]
        return m.normalisation.denormalise_outputs(mean), var * span**2

    def analytic_part(self, inputs: Vec) -> Vec | None:
        ls = self.manifest.limit_surface
        if ls is None:
            return None
        thesis = np.asarray(inputs)[:, : len(THESIS_INPUTS)]  # a hybrid's residual may see the pose; physics not
        return predict_transforms(thesis, ls.length_m, ls.width_m, ls.c_m, ls.pusher_friction, ls.steps_count)

    def _head_forward(self, head: Head, x: Vec) -> Vec:
        h = x
        for layer in head.layers:
            h = _ACTIVATIONS[layer.activation](h @ self.weights[layer.weight] + self.weights[layer.bias])
        return h

    def _heads_predict(self, inputs: Vec, member: int = 0) -> Vec:
        m = self.manifest
        assert m.normalisation is not None
        x = m.normalisation.normalise_inputs(np.atleast_2d(np.asarray(inputs, dtype=float)))
        out = np.empty((x.shape[0], len(m.outputs)))
        for head in m.heads:
            if head.role != "mean" or head.member != member:
                continue
            h = self._head_forward(head, x)
            for j, name in enumerate(head.outputs):
                out[:, m.outputs.index(name)] = h[:, j]
        return m.normalisation.denormalise_outputs(out)

    def folded_heads(self, member: int = 0) -> list[tuple[list[str], list[tuple[Vec, Vec, Activation]]]]:
        """The mean heads of one member (0: the model's own) with the normalisation folded into their first and
        (linear) last layers: (output indices, [(W, b, activation)]) that map physical inputs to physical outputs
        with nothing else to do. Exact: input scaling is affine before the first matmul; output scaling is affine
        after a linear last layer."""
        m = self.manifest
        if m.normalisation is None or m.kind == "sparse_gp":
            raise ValueError(f"{m.model_id}: a {m.kind} model has no layers to fold")
        offset, span = m.normalisation.input_scaling()
        out_offset, out_span = m.normalisation.output_scaling()
        folded = []
        for head in m.heads:
            if head.role != "mean" or head.member != member:
                continue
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


def check_distribution(artifact: ModelArtifact) -> ModelArtifact:
    """ArtifactFormatError unless a model with uncertainty gives finite means and positive definite covariances
    over its training range (the normalisation's corners and centre): a NaN or non-positive variance, or a
    covariance that is not one, is refused before it is written and when it is loaded."""
    m = artifact.manifest
    if m.uncertainty is None:
        return artifact
    where = artifact.source or m.model_id
    n = m.normalisation
    probe = np.zeros((1, len(m.inputs))) if n is None else np.array([n.inputs_a, n.inputs_b])
    if n is not None:
        probe = np.vstack([probe, probe.mean(axis=0)])
    try:
        mean, cov = artifact.predict_distribution(probe)
        if not np.isfinite(mean).all():
            raise UncertaintyError("the mean holds NaN or infinite values")
        check_covariance(cov, "predicted covariance")
    except UncertaintyError as exc:
        raise ArtifactFormatError(f"{where}: {exc}") from None
    return artifact


def write_artifact(folder: Path, manifest: Manifest, weights: dict[str, Vec]) -> Path:
    """Write the model (checked first) into `folder`; the manifest is written last, so a folder with a manifest
    holds a complete model."""
    check_distribution(ModelArtifact(manifest, weights))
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
    if raw.get("version") not in READABLE_VERSIONS:
        raise ArtifactFormatError(
            f"{path}: model artifact format version {raw.get('version')!r}; this pushlab reads "
            f"{', '.join(map(str, READABLE_VERSIONS))}"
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
    return check_distribution(ModelArtifact(manifest, weights, folder))
