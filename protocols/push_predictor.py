"""The planner's push predictor (thesis 4.3): a model artifact made fast for the many predictions a planner asks
for. Batched (one matmul per layer for a whole sampling call) and cached (a planner asks for the same push from
the same state again and again: a repeated input is a dict lookup). Loads from the artifact alone: no learner,
no torch.

For an "mlp" artifact the normalisation is folded into the first and last layers (`ModelArtifact.folded_heads`),
so a prediction is the bare forward pass of the weights; heads that share no outputs run one after another. A
"limit_surface" artifact integrates the analytic model (`protocols/limit_surface.py`); a "hybrid" adds its
heads' residual to that. An ensemble's mean is the mean of its members' folded passes. `predict_distribution`
gives each push's mean and covariance for a model with uncertainty (`protocols/model_uncertainty.py`).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from protocols.model_artifact import ModelArtifact, load_artifact
from protocols.model_uncertainty import UncertaintyError

Vec = NDArray[np.float64]
Row = tuple[float, float, float, float, float]

_ACT: dict[str, Callable[[Vec], Vec]] = {
    "linear": lambda v: v,
    "relu": lambda v: np.maximum(v, 0.0, out=v),
    "tanh": lambda v: np.tanh(v, out=v),
    "sigmoid": lambda v: 1.0 / (1.0 + np.exp(-v)),
    "elu": lambda v: np.where(v > 0, v, np.expm1(np.minimum(v, 0.0))),
}


class PushPredictor:
    """`predict(inputs)`: (n, 5) thesis inputs (9 with the box's pose: `takes_pose`) -> (n, 3) transforms;
    `predict_one(row)`: one push, cached."""

    def __init__(self, artifact: ModelArtifact, cache_size: int = 100_000) -> None:
        if cache_size < 0:
            raise ValueError(f"cache size must be >= 0, got {cache_size}")
        self.artifact = artifact
        self.model_id = artifact.manifest.model_id
        self.cache_size = cache_size
        self._cache: OrderedDict[tuple[float, ...], tuple[float, float, float]] = OrderedDict()
        self.cache_hits = self.cache_misses = 0
        m = artifact.manifest
        # one list of folded heads per ensemble member (one member for every other model)
        self._members: list[list[tuple[list[int], list[tuple[np.ndarray, np.ndarray, str]]]]] = []
        if m.kind in ("mlp", "hybrid"):  # float32 weights: batched matmuls twice as fast; errors 1e-7 relative
            for member in range(artifact.members_count):
                heads = []
                for outputs, layers in artifact.folded_heads(member):
                    f32: list[tuple[np.ndarray, np.ndarray, str]] = [
                        (w.astype(np.float32), b.astype(np.float32), str(act)) for w, b, act in layers
                    ]
                    heads.append(([m.outputs.index(o) for o in outputs], f32))
                self._members.append(heads)

    @classmethod
    def load(cls, folder: Path, cache_size: int = 100_000) -> PushPredictor:
        return cls(load_artifact(folder), cache_size)

    @property
    def has_uncertainty(self) -> bool:
        return self.artifact.has_uncertainty

    @property
    def tail_dof(self) -> float | None:
        """The Student-t's degrees of freedom around `predict_distribution`'s mean; None: Gaussian."""
        return self.artifact.tail_dof

    @property
    def takes_pose(self) -> bool:
        """Whether each push's inputs end with the box's pose on the table (model_artifact.POSE_INPUTS)."""
        return self.artifact.manifest.takes_pose

    def _inputs_named(self) -> str:
        return ", ".join(self.artifact.manifest.inputs)

    def _checked(self, inputs: Vec) -> Vec:
        x = np.atleast_2d(np.asarray(inputs, dtype=float))
        width = len(self.artifact.manifest.inputs)
        if x.ndim != 2 or x.shape[1] != width:
            raise ValueError(f"inputs of model {self.model_id} must be (n, {width}) rows of {self._inputs_named()}; "
                             f"got {x.shape}")  # fmt: skip
        if not np.isfinite(x).all():
            raise ValueError("inputs hold NaN or infinite values")
        return x

    def predict(self, inputs: Vec) -> Vec:
        """(n, 5) thesis inputs -> (n, 3) mean transforms."""
        x = self._checked(inputs)
        if not self._members:
            return self.artifact.predict(x)
        x32 = x.astype(np.float32)
        out = self._member_pass(x32, self._members[0])
        for heads in self._members[1:]:
            out += self._member_pass(x32, heads)
        out /= len(self._members)
        analytic = self.artifact.analytic_part(x)  # a hybrid: the analytic model plus its learned residual
        return out if analytic is None else analytic + out

    def predict_distribution(self, inputs: Vec) -> tuple[Vec, Vec]:
        """(n, 5) thesis inputs -> (n, 3) means and (n, 3, 3) covariances (m, m, rad); UncertaintyError, naming
        the model, for one that has no uncertainty."""
        x = self._checked(inputs)
        if not self.has_uncertainty:
            raise UncertaintyError(f"model {self.model_id} has no uncertainty (a point model): it gives no covariance")
        return self.artifact.predict_distribution(x)

    def _member_pass(
        self, x32: np.ndarray, heads: list[tuple[list[int], list[tuple[np.ndarray, np.ndarray, str]]]]
    ) -> Vec:
        if len(heads) == 1:  # N1, N2, searched networks: one forward pass, outputs in order
            return self._forward(x32, heads[0][1]).astype(np.float64)
        out = np.empty((len(x32), 3))
        for idx, layers in heads:
            out[:, idx] = self._forward(x32, layers)
        return out

    @staticmethod
    def _forward(x: np.ndarray, layers: list[tuple[np.ndarray, np.ndarray, str]]) -> np.ndarray:
        h = x
        for w, b, act in layers:
            h = _ACT[act](h @ w + b)
        return h

    def predict_one(self, row: Row | tuple[float, ...]) -> tuple[float, float, float]:
        key = tuple(float(v) for v in row)
        width = len(self.artifact.manifest.inputs)
        if len(key) != width:
            raise ValueError(f"a push for model {self.model_id} is {width} numbers ({self._inputs_named()}), "
                             f"got {len(key)}")  # fmt: skip
        hit = self._cache.get(key)
        if hit is not None:
            self.cache_hits += 1
            self._cache.move_to_end(key)
            return hit
        self.cache_misses += 1
        y = self.predict(np.array([key]))[0]
        value = (float(y[0]), float(y[1]), float(y[2]))
        if self.cache_size:
            self._cache[key] = value
            if len(self._cache) > self.cache_size:
                self._cache.popitem(last=False)
        return value
