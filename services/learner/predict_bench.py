"""`pushlab bench predict`: the planner's predictor (protocols/push_predictor.py) against a bare forward pass of
the same weights in the same run: numpy (x @ W + b, relu) and torch (eager, inference mode), single predictions
and batches. Goal: the predictor at >= 0.5x the faster bare pass, single and batched."""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from protocols import model_artifact as ma
from protocols.push_predictor import PushPredictor
from services.runtime.goal_line import Goal

SINGLE_CALLS = 5000
BATCH_CALLS = 200


def random_n2_artifact(seed: int = 0) -> ma.ModelArtifact:
    """An N2-shaped (5-128-64-32-3 relu) artifact of random weights: the bench needs shapes, not skill."""
    rng = np.random.default_rng(seed)
    sizes = (5, 128, 64, 32, 3)
    weights, layers = {}, []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        weights[f"l{i}.w"], weights[f"l{i}.b"] = rng.normal(0, 1 / np.sqrt(a), (a, b)), rng.normal(0, 0.1, b)
        layers.append(ma.Layer(weight=f"l{i}.w", bias=f"l{i}.b", activation="relu" if i < 3 else "linear"))
    manifest = ma.Manifest(
        model_id="bench-n2", architecture="N2", created_ns=0,
        normalisation=ma.Normalisation(inputs_a=(0.0,) * 5, inputs_b=(1.0,) * 5, outputs_a=(0.0,) * 3,
                                       outputs_b=(0.05, 0.05, 0.3)),
        heads=(ma.Head(outputs=ma.THESIS_OUTPUTS, layers=tuple(layers)),),
        data=ma.DataRef(datasets=("none",), sha256="0" * 64, rows=0),
    )  # fmt: skip
    return ma.ModelArtifact(manifest, weights)


def _rate(fn: Callable[[np.ndarray], object], inputs: list[np.ndarray], per_call: int) -> float:
    fn(inputs[0])
    best = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        for x in inputs:
            fn(x)
        best = max(best, len(inputs) * per_call / (time.perf_counter() - t0))
    return best


def run_predict_bench(model: Path | None, batch: int, console: Console, goal: Goal) -> int:
    """The bench; `goal` holds the limit `ratio` (predictor / the fastest bare pass, `pushlab bench predict`)."""
    import torch

    torch.set_num_threads(1)
    artifact = ma.load_artifact(model) if model else random_n2_artifact()
    predictor = PushPredictor(artifact, cache_size=0)
    heads = artifact.folded_heads()
    if len(heads) != 1:
        console.print("[yellow]a multi-head model: the bare passes run its first head only[/]")
    layers = heads[0][1]
    acts = [a for _, _, a in layers]
    np_layers = [(w.astype(np.float64), b.astype(np.float64)) for w, b, _ in layers]

    def bare_numpy(x: np.ndarray) -> np.ndarray:
        h = x
        for (w, b), act in zip(np_layers, acts, strict=True):
            h = h @ w + b
            if act == "relu":
                h = np.maximum(h, 0.0)
        return h

    mods: list[torch.nn.Module] = []
    for (w, b), act in zip(np_layers, acts, strict=True):
        lin = torch.nn.Linear(*w.shape)
        with torch.no_grad():
            lin.weight.copy_(torch.from_numpy(w.T.copy()))
            lin.bias.copy_(torch.from_numpy(b))
        mods += [lin, torch.nn.ReLU()] if act == "relu" else [lin]
    net = torch.nn.Sequential(*mods).float().eval()  # torch's usual precision

    def bare_torch(x: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return net(torch.from_numpy(x.astype(np.float32))).numpy()

    rng = np.random.default_rng(1)
    singles = [rng.uniform(0, 1, (1, 5)) for _ in range(SINGLE_CALLS)]
    batches = [rng.uniform(0, 1, (batch, 5)) for _ in range(BATCH_CALLS)]
    assert np.allclose(predictor.predict(batches[0]), bare_numpy(batches[0]), atol=1e-5)  # float32 weights
    passes = {
        "predictor (PushPredictor.predict)": predictor.predict,
        "bare numpy forward (float64)": bare_numpy,
        "bare torch forward (eager, float32)": bare_torch,
    }
    rows = {name: (_rate(fn, singles, 1), _rate(fn, batches, batch)) for name, fn in passes.items()}
    cached = PushPredictor(artifact)
    repeated = [tuple(float(v) for v in singles[i % 50][0]) for i in range(SINGLE_CALLS)]
    cached_rate = _rate(lambda row: cached.predict_one(row), repeated, 1)  # type: ignore[arg-type]
    table = Table(title=f"predictions per second, {artifact.manifest.model_id}, one thread", title_justify="left")
    for col in ("forward pass", "single", f"batch of {batch}"):
        table.add_column(col, justify="right" if col != "forward pass" else "left")
    for name, (single, batched) in rows.items():
        table.add_row(name, f"{single:,.0f}", f"{batched:,.0f}")
    table.add_row("predictor, repeated push (cache hits)", f"{cached_rate:,.0f}", "")
    console.print(table)
    best_single = max(rows["bare numpy forward (float64)"][0], rows["bare torch forward (eager, float32)"][0])
    best_batch = max(rows["bare numpy forward (float64)"][1], rows["bare torch forward (eager, float32)"][1])
    single_ratio = rows["predictor (PushPredictor.predict)"][0] / best_single
    batch_ratio = rows["predictor (PushPredictor.predict)"][1] / best_batch
    console.print(f"predictor / fastest bare pass: single {single_ratio:.2f}x, batched {batch_ratio:.2f}x")
    goal.judge("ratio", single_ratio, f"single {single_ratio:.2f}x", "single")
    goal.judge("ratio", batch_ratio, f"batched {batch_ratio:.2f}x", "batched")
    console.print(goal.line(f"{goal.text()}, single and batched"), soft_wrap=True)
    return goal.exit_code
