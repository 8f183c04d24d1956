"""`pushlab bench active` from the runs to the results file: the held-out test set first, then one run a
(strategy, seed) in worker processes (spawned: one torch thread, one renderer each) behind progress bars, each
finished run written to `active.json` as it comes (a stopped bench keeps what it measured)."""

from __future__ import annotations

import json
import multiprocessing
import queue
import shutil
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from services.tools.active_bench.active_run import RunResult, RunSpec, Strategy, held_out_set, run_one

RESULTS_FILE = "active.json"
PROGRESS_EVERY = 10  # pushes between a worker's progress reports


def checkpoints(pushes: int, first: int, every: int) -> tuple[int, ...]:
    """The push counts a version is trained at: `first`, then every `every`, and the budget's last push."""
    if not 0 < first <= pushes or every <= 0:
        raise ValueError(f"need 0 < first ({first}) <= pushes ({pushes}) and every > 0 ({every})")
    points = {first, pushes, *range(every, pushes + 1, every)}
    return tuple(sorted(n for n in points if n >= first))


def _report(progress: Any, key: str, n: int) -> None:
    if n % PROGRESS_EVERY == 0:
        progress.put((key, n))


def _run_worker(spec: RunSpec, progress: Any) -> RunResult:
    from functools import partial

    return run_one(spec, partial(_report, progress))


def write_results(out: Path, runs: Sequence[RunResult], meta: dict[str, object]) -> Path:
    path = out / RESULTS_FILE
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({**meta, "runs": [r.as_json() for r in runs]}, indent=1))
    tmp.replace(path)
    return path


def read_results(path: Path) -> tuple[dict[str, Any], list[RunResult]]:
    raw = json.loads(path.read_text())
    runs = [RunResult.from_json(r) for r in raw.pop("runs")]
    return raw, runs


def _held_out_rows(folder: Path) -> int:
    from protocols import push_dataset

    try:
        return push_dataset.read_table(folder).num_rows
    except (OSError, ValueError, push_dataset.DatasetFormatError):
        return 0


def _finished_runs(out: Path, meta: dict[str, object], resume: bool) -> list[RunResult]:
    """The runs a stopped bench in `out` finished (with `resume`); FileExistsError for a folder that holds a
    bench not to be resumed or one of another budget."""
    if not (out / "held-out").exists():
        return []
    if not resume:
        raise FileExistsError(f"{out} holds a bench already: give another --out, or --resume to finish it")
    path = out / RESULTS_FILE
    if not path.exists():
        return []
    saved, runs = read_results(path)
    for key in ("pushes", "test_pushes", "checkpoints"):
        if saved.get(key) != meta[key]:
            raise FileExistsError(f"{out}: its bench has {key} {saved.get(key)}, not {meta[key]}: it cannot go on")
    return runs


def run_active_bench(
    config: str,
    out: Path,
    strategies: Sequence[Strategy],
    seeds: Sequence[int],
    pushes: int,
    test_pushes: int,
    points: tuple[int, ...],
    workers: int,
    offline_check: bool,
    on_progress: Callable[[str, int, int], None],
    on_done: Callable[[RunResult], None] = lambda r: None,
    resume: bool = False,
) -> list[RunResult]:
    """`on_progress(key, done, total)` for the held-out set ('held-out') and each run ('<strategy> seed <s>').
    `resume`: `out` holds a stopped bench of the same budget and checkpoints: its finished runs are kept, the
    rest (and a held-out set left short) made again."""
    test_set = out / "held-out"
    meta: dict[str, object] = {
        "config": config, "pushes": pushes, "test_pushes": test_pushes, "checkpoints": list(points),
        "seeds": list(seeds), "strategies": list(strategies),
    }  # fmt: skip
    specs = [
        RunSpec(s, seed, pushes, points, config, str(out / f"{s}-seed{seed}"), str(test_set), offline_check)
        for seed in seeds
        for s in strategies
    ]
    results = _finished_runs(out, meta, resume)
    done = {(r.strategy, r.seed) for r in results}
    results = [r for r in results if (r.strategy, r.seed) in {(s.strategy, s.seed) for s in specs}]
    specs_left = [s for s in specs if (s.strategy, s.seed) not in done]
    for spec in specs_left:
        shutil.rmtree(spec.work, ignore_errors=True)  # a run cut short: made again from its seed
    out.mkdir(parents=True, exist_ok=True)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        reports = manager.Queue()

        def drain() -> None:
            while True:
                try:
                    key, n = reports.get_nowait()
                except queue.Empty:
                    return
                on_progress(key, n, test_pushes if key == "held-out" else pushes)

        def until_done(futures: set[Future[Any]]) -> None:
            while futures:
                finished, futures = wait(futures, timeout=0.5, return_when=FIRST_COMPLETED)
                drain()
                for f in finished:
                    got = f.result()
                    if isinstance(got, RunResult):
                        results.append(got)
                        write_results(out, results, {**meta, "partial": len(results) < len(specs)})
                        on_done(got)

        try:
            on_progress("held-out", 0, test_pushes)
            if _held_out_rows(test_set) != test_pushes:
                shutil.rmtree(test_set, ignore_errors=True)
                until_done({pool.submit(held_out_set, config, str(test_set), test_pushes, seeds[0])})
            on_progress("held-out", test_pushes, test_pushes)
            until_done({pool.submit(_run_worker, spec, reports) for spec in specs_left})
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    order: dict[tuple[str, int], int] = {(s.strategy, s.seed): i for i, s in enumerate(specs)}
    results.sort(key=lambda r: order[(r.strategy, r.seed)])
    write_results(out, results, meta)
    return results
