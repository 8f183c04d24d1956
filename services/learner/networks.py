"""The networks of thesis 3.3.3-3.3.4 as specs (what a model is) and their torch modules (how it is trained),
the SE(2) loss of thesis 3.3.2 in torch, and the export of trained weights into a model artifact's heads."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
import torch
from torch import nn

from protocols import model_artifact as ma

Activation = Literal["linear", "tanh", "relu"]
Optimizer = Literal["adam", "nadam", "rmsprop"]


@dataclass(frozen=True)
class LayerSpec:
    units: int
    activation: Activation = "relu"
    dropout: float = 0.0  # after the layer's activation


@dataclass(frozen=True)
class NetSpec:
    """One network predicting all three outputs (N1, N2 and the searched ones)."""

    name: str
    hidden: tuple[LayerSpec, ...]
    input_activation: Activation = "linear"
    optimizer: Optimizer = "adam"
    learning_rate: float = 0.001
    l2: float = 0.0  # weight of sum(w^2) over the layers' weights, added to the loss (Keras' kernel l2)
    loss: Literal["se2", "mse"] = "se2"

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> NetSpec:
        hidden = tuple(LayerSpec(**layer) for layer in raw["hidden"])
        known = {k: v for k, v in raw.items() if k != "extra"}  # studies of this stop's first runs stored an unused one
        return cls(**{**known, "hidden": hidden})


#: thesis 3.3.3 N1: one hidden layer of 100 relu units, Adam, no regularisation
N1 = NetSpec("N1", (LayerSpec(100, "relu"),))
#: thesis 3.3.3 N2: 128-64-32 relu, dropout 0.3 after the first and second layers, l2 (the thesis gives no weight:
#: table 3.2's default 0.0007), Adam
N2 = NetSpec("N2", (LayerSpec(128, "relu", 0.3), LayerSpec(64, "relu", 0.3), LayerSpec(32, "relu")), l2=0.0007)

_ACTIVATIONS: dict[str, type[nn.Module]] = {"linear": nn.Identity, "tanh": nn.Tanh, "relu": nn.ReLU}


class PushNet(nn.Module):
    """Normalised inputs -> input activation -> hidden layers (linear, activation, dropout) -> linear outputs."""

    def __init__(self, spec: NetSpec, n_in: int = 5, n_out: int = 3) -> None:
        super().__init__()
        self.spec = spec
        self.input_activation = _ACTIVATIONS[spec.input_activation]()
        layers: list[nn.Module] = []
        width = n_in
        for layer in spec.hidden:
            layers += [nn.Linear(width, layer.units), _ACTIVATIONS[layer.activation]()]
            if layer.dropout > 0:
                layers.append(nn.Dropout(layer.dropout))
            width = layer.units
        layers.append(nn.Linear(width, n_out))
        self.body = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(self.input_activation(x))

    def linears(self) -> list[nn.Linear]:
        return [m for m in self.body if isinstance(m, nn.Linear)]

    def l2_penalty(self) -> torch.Tensor:
        return sum((lin.weight**2).sum() for lin in self.linears())  # type: ignore[return-value]


def make_optimizer(spec: NetSpec, params: Any) -> torch.optim.Optimizer:
    if spec.optimizer == "adam":  # the fused kernel: 20 % less time per step of N2 on this CPU (measured)
        return torch.optim.Adam(params, lr=spec.learning_rate, fused=True)
    if spec.optimizer == "nadam":
        return torch.optim.NAdam(params, lr=spec.learning_rate)
    return torch.optim.RMSprop(params, lr=spec.learning_rate)


def se2_loss(pred: torch.Tensor, target: torch.Tensor, rotation_weight: float) -> torch.Tensor:
    """Mean thesis SE(2) distance (eq. 3.4) between predicted and true transforms, physical units, yaw wrapped."""
    d = pred - target
    dyaw = torch.atan2(torch.sin(d[:, 2]), torch.cos(d[:, 2]))
    return (torch.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + 1e-12) + rotation_weight * dyaw.abs()).mean()


def linear_arrays(lin: nn.Linear) -> tuple[np.ndarray, np.ndarray]:
    """A torch layer's weight as the artifact's (in, out) float64 array, and its bias."""
    return lin.weight.detach().cpu().double().numpy().T.copy(), lin.bias.detach().cpu().double().numpy().copy()


def net_layers(net: PushNet, prefix: str = "") -> tuple[list[ma.Layer], dict[str, np.ndarray]]:
    """The artifact layers and weights ((in, out) arrays) of a trained network; the input activation becomes
    an identity layer carrying it."""
    layers: list[ma.Layer] = []
    weights: dict[str, np.ndarray] = {}
    if net.spec.input_activation != "linear":
        n_in = net.linears()[0].in_features
        weights[f"{prefix}in.w"], weights[f"{prefix}in.b"] = np.eye(n_in), np.zeros(n_in)
        layers.append(ma.Layer(weight=f"{prefix}in.w", bias=f"{prefix}in.b", activation=net.spec.input_activation))
    linears = net.linears()
    activations = [layer.activation for layer in net.spec.hidden] + ["linear"]
    for i, (lin, act) in enumerate(zip(linears, activations, strict=True)):
        w, b = f"{prefix}l{i}.w", f"{prefix}l{i}.b"
        weights[w], weights[b] = linear_arrays(lin)
        layers.append(ma.Layer(weight=w, bias=b, activation=act))
    return layers, weights


def load_layers(net: PushNet, artifact: ma.ModelArtifact) -> None:
    """Set a network's weights from an artifact of one network head of the same shape (what net_layers wrote)."""
    heads = [h for h in artifact.manifest.heads if h.role == "mean" and h.member == 0]
    layers = [layer for layer in heads[0].layers if not layer.weight.endswith("in.w")] if len(heads) == 1 else []
    linears = net.linears()
    shapes = [artifact.weights[layer.weight].shape for layer in layers]
    if len(heads) != 1 or shapes != [(lin.in_features, lin.out_features) for lin in linears]:
        raise ValueError(f"model {artifact.manifest.model_id} is not a {net.spec.name} of the same shape: {shapes}")
    with torch.no_grad():
        for lin, layer in zip(linears, layers, strict=True):
            lin.weight.copy_(torch.tensor(artifact.weights[layer.weight].T, dtype=lin.weight.dtype))
            lin.bias.copy_(torch.tensor(artifact.weights[layer.bias], dtype=lin.bias.dtype))
