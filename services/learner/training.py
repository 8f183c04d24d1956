"""Training of the thesis's models in torch: the networks (N1, N2, searched) on the thesis 3.3.3 protocol, and
B0's separate models. Each result is a model artifact in memory (heads + normalisation) with its learning curve.
No I/O: arrays in, artifacts out."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from protocols import model_artifact as ma
from services.learner.config import LearnerConfig, TrainingProtocol
from services.learner.features import PushData, Split
from services.learner.networks import (
    NetSpec,
    PushNet,
    linear_arrays,
    load_layers,
    make_optimizer,
    net_layers,
    se2_loss,
)


@dataclass
class TrainedModel:
    artifact: ma.ModelArtifact
    train_losses: list[float] = field(default_factory=list)  # per epoch, SE(2) (m)
    validation_losses: list[float] = field(default_factory=list)
    seconds: float = 0.0
    final_train_m: float = 0.0  # SE(2) loss on the whole training set after training, dropout off


def fit_normalisation(data: PushData, kind: str) -> ma.Normalisation:
    """Thesis 3.3.3: min-max over the training set (z-score selectable)."""
    if kind == "minmax":
        a_in, b_in, a_out, b_out = data.x.min(0), data.x.max(0), data.y.min(0), data.y.max(0)
    else:
        a_in, b_in, a_out, b_out = data.x.mean(0), data.x.std(0), data.y.mean(0), data.y.std(0)
    return ma.Normalisation(
        kind="minmax" if kind == "minmax" else "zscore",
        inputs_a=tuple(float(v) for v in a_in),
        inputs_b=tuple(float(v) for v in b_in),
        outputs_a=tuple(float(v) for v in a_out),
        outputs_b=tuple(float(v) for v in b_out),
    )


def pick_device(choice: str) -> torch.device:
    if choice == "cuda" or (choice == "auto" and torch.cuda.is_available()):
        if not torch.cuda.is_available():
            raise RuntimeError("device 'cuda' asked for, but torch sees no CUDA device")
        return torch.device("cuda")
    return torch.device("cpu")


def _manifest(model_id: str, architecture: str, norm: ma.Normalisation, heads: tuple[ma.Head, ...], data: ma.DataRef,
              training: dict[str, object], inputs: tuple[str, ...]) -> ma.Manifest:  # fmt: skip
    return ma.Manifest(
        model_id=model_id,
        architecture=architecture,
        created_ns=time.time_ns(),
        inputs=inputs,
        normalisation=norm,
        heads=heads,
        data=data,
        training=training,
    )


def start_training(
    split: Split, cfg: LearnerConfig, seed: int
) -> tuple[torch.Generator, torch.device, ma.Normalisation]:
    """Seeded torch, the minibatch generator, the device, and the normalisation fitted on the training set."""
    # subnormal floats (weights and activations decaying under l2, tanh near 0) ran a 1024-1024-64-512 net 10x
    # slower on this CPU (85 ms a step instead of 8); flushing them to zero changes nothing a loss can see
    torch.set_flush_denormal(True)
    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    return generator, pick_device(cfg.device), fit_normalisation(split.train, cfg.normalisation)


def train_net(
    spec: NetSpec,
    split: Split,
    cfg: LearnerConfig,
    seed: int,
    data_ref: ma.DataRef,
    model_id: str | None = None,
    on_epoch: Callable[[int, float, float], None] = lambda epoch, train, val: None,
    protocol: TrainingProtocol | None = None,
    init: ma.ModelArtifact | None = None,
) -> TrainedModel:
    """Train one network on the thesis protocol: `epochs` x `train_steps` minibatches of the training set, each
    epoch ending with the SE(2) loss on the validation set. Losses are reported in metres (SE(2) distance; for
    an MSE-trained net the training loss is its MSE's square root scale, the validation loss still SE(2)).
    `init` (fine-tuning, e.g. to another object): start from that network of the same spec and inputs, in its
    normalisation."""
    t0 = time.perf_counter()
    generator, device, norm = start_training(split, cfg, seed)
    if init is not None:
        if init.manifest.normalisation is None or init.manifest.inputs != split.train.inputs:
            raise ValueError(f"model {init.manifest.model_id} cannot start a {spec.name} of these inputs")
        norm = init.manifest.normalisation
    x_tr = torch.tensor(norm.normalise_inputs(split.train.x), dtype=torch.float32, device=device)
    y_tr = torch.tensor(split.train.y, dtype=torch.float32, device=device)
    x_va = torch.tensor(norm.normalise_inputs(split.validation.x), dtype=torch.float32, device=device)
    y_va = torch.tensor(split.validation.y, dtype=torch.float32, device=device)
    out_offset, out_span = _tensor_scaling(norm, device)
    net = PushNet(spec, n_in=split.train.x.shape[1])
    if init is not None:
        load_layers(net, init)
    net = net.to(device)
    optimizer = make_optimizer(spec, net.parameters())
    w = cfg.rotation_weight_m_per_rad
    p = protocol or cfg.protocol
    # the loss is the distance between poses in physical units, divided by the training set's mean movement: l2
    # weights then mean what they meant in the thesis, whose losses saw min-max normalised outputs (of order 1)
    loss_scale_m = max(float(se2_loss(torch.zeros_like(y_tr), y_tr, w)), 1e-6)

    def loss_of(pred_norm: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        pred = pred_norm * out_span + out_offset
        if spec.loss == "se2":
            return se2_loss(pred, target, w) / loss_scale_m
        return ((pred - target) ** 2).mean() / loss_scale_m**2

    train_losses: list[float] = []
    validation_losses: list[float] = []
    for epoch in range(p.epochs_count):
        mean_loss = train_epoch(net, optimizer, loss_of, x_tr, y_tr, p, generator)
        with torch.inference_mode():  # the whole validation set once: what minibatches of it would estimate
            val = float(se2_loss(net(x_va) * out_span + out_offset, y_va, w))
        train_losses.append(mean_loss * loss_scale_m)
        validation_losses.append(val)
        on_epoch(epoch, train_losses[-1], validation_losses[-1])
    with torch.inference_mode():
        final_train = float(se2_loss(net(x_tr) * out_span + out_offset, y_tr, w))
    layers, weights = net_layers(net.cpu())
    seconds = time.perf_counter() - t0
    manifest = _manifest(
        model_id or f"{spec.name}-{seed}",
        spec.name,
        norm,
        (ma.Head(outputs=ma.THESIS_OUTPUTS, layers=tuple(layers)),),
        data_ref,
        {"spec": spec.as_dict(), "protocol": p.model_dump(), "seed": seed, "seconds": round(seconds, 3),
         "train_losses": train_losses, "validation_losses": validation_losses,
         "device": str(device), "rotation_weight_m_per_rad": w,
         **({"warm_start_from": init.manifest.model_id} if init is not None else {})},
        split.train.inputs,
    )  # fmt: skip
    return TrainedModel(ma.ModelArtifact(manifest, weights), train_losses, validation_losses, seconds, final_train)


def train_epoch(
    net: PushNet, optimizer: torch.optim.Optimizer, loss_of: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    x: torch.Tensor, y: torch.Tensor, p: TrainingProtocol, generator: torch.Generator, clip_norm: float = 0.0,
) -> float:  # fmt: skip
    """One epoch of the thesis protocol: `train_steps_count` minibatches drawn with replacement, the network's
    l2 penalty added, gradients clipped to `clip_norm` when it is > 0; the mean training loss. Leaves the network
    in eval mode (dropout off) for the validation that follows."""
    net.train()
    total = torch.zeros((), device=x.device)
    batch = min(p.batch_size_count, len(x))
    draws = torch.randint(0, len(x), (p.train_steps_count, batch), generator=generator).to(x.device)
    for idx in draws:
        optimizer.zero_grad(set_to_none=True)
        loss = loss_of(net(x[idx]), y[idx])
        if net.spec.l2 > 0:
            loss = loss + net.spec.l2 * net.l2_penalty()
        loss.backward()
        if clip_norm > 0:
            nn.utils.clip_grad_norm_(net.parameters(), clip_norm)
        optimizer.step()
        total += loss.detach()
    net.eval()
    return float(total) / p.train_steps_count


def _tensor_scaling(norm: ma.Normalisation, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    offset, span = norm.output_scaling()
    return (
        torch.tensor(offset, dtype=torch.float32, device=device),
        torch.tensor(span, dtype=torch.float32, device=device),
    )


def normalised_training_set(split: Split, cfg: LearnerConfig) -> tuple[ma.Normalisation, np.ndarray, np.ndarray]:
    """The normalisation fitted on the training set, and the training inputs and outputs normalised by it."""
    norm = fit_normalisation(split.train, cfg.normalisation)
    offset, span = norm.output_scaling()
    return norm, norm.normalise_inputs(split.train.x), (split.train.y - offset) / span


def fit_b0(
    split: Split, cfg: LearnerConfig, seed: int, data_ref: ma.DataRef, model_id: str | None = None
) -> TrainedModel:
    """Thesis 3.3.3 B0: least-squares linear models for x and y, and for yaw an MLP of 100 relu units trained
    with L-BFGS for 200 iterations and l2 1e-4 (scikit-learn's MLPRegressor defaults the thesis used; its
    batch size of 200 does not apply to L-BFGS, which takes the whole set), all on normalised features."""
    t0 = time.perf_counter()
    torch.manual_seed(seed)
    norm, x, y = normalised_training_set(split, cfg)
    design = np.column_stack([x, np.ones(len(x))])
    coef, *_ = np.linalg.lstsq(design, y[:, :2], rcond=None)
    n_in = x.shape[1]
    weights: dict[str, np.ndarray] = {"x.w": coef[:n_in, 0:1].copy(), "x.b": coef[n_in, 0:1].copy()}
    weights["y.w"], weights["y.b"] = coef[:n_in, 1:2].copy(), coef[n_in, 1:2].copy()
    xt = torch.tensor(x, dtype=torch.float64)
    yt = torch.tensor(y[:, 2:3], dtype=torch.float64)
    mlp = nn.Sequential(nn.Linear(n_in, 100), nn.ReLU(), nn.Linear(100, 1)).double()
    opt = torch.optim.LBFGS(mlp.parameters(), max_iter=200, line_search_fn="strong_wolfe")
    alpha = 1e-4

    def closure() -> torch.Tensor:
        opt.zero_grad()
        penalty = sum((m.weight**2).sum() for m in mlp if isinstance(m, nn.Linear))
        loss = 0.5 * ((mlp(xt) - yt) ** 2).mean() + alpha * 0.5 * penalty / len(xt)  # scikit-learn's objective
        loss.backward()
        return loss

    opt.step(closure)
    first, last = mlp[0], mlp[2]
    assert isinstance(first, nn.Linear) and isinstance(last, nn.Linear)
    weights["yaw.w0"], weights["yaw.b0"] = linear_arrays(first)
    weights["yaw.w1"], weights["yaw.b1"] = linear_arrays(last)
    heads = (
        ma.Head(outputs=("x_t_m",), layers=(ma.Layer(weight="x.w", bias="x.b"),)),
        ma.Head(outputs=("y_t_m",), layers=(ma.Layer(weight="y.w", bias="y.b"),)),
        ma.Head(
            outputs=("yaw_t_rad",),
            layers=(
                ma.Layer(weight="yaw.w0", bias="yaw.b0", activation="relu"),
                ma.Layer(weight="yaw.w1", bias="yaw.b1"),
            ),
        ),
    )
    seconds = time.perf_counter() - t0
    manifest = _manifest(
        model_id or f"B0-{seed}", "B0", norm, heads, data_ref,
        {"x, y": "least squares", "yaw": "MLP 100 relu, L-BFGS 200 iterations, l2 1e-4", "seed": seed,
         "seconds": round(seconds, 3)}, split.train.inputs,
    )  # fmt: skip
    return TrainedModel(ma.ModelArtifact(manifest, weights), seconds=seconds)
