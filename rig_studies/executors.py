"""An order-preserving parallel map over picklable items, for every study: a local
process pool by default, a Dask distributed cluster when given a scheduler address.
Results come back in the order of ``items`` whatever the executor and whatever order
the runs finish in, so the same items give the same list on every executor."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from rig_loop.ensemble import BATCH_RUNS


def default_workers() -> int:
    """Worker count of the local pool: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def _progress_bar(total: int, description: str, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, desc=description or None, unit="run", dynamic_ncols=True)


def execute(
    fn: Callable[[Any], Any],
    items: Iterable[Any],
    *,
    scheduler: str | None = None,
    max_workers: int | None = None,
    progress: bool = True,
    description: str = "",
) -> list:
    """``[fn(item) for item in items]``, computed in parallel, in the order of ``items``.

    - ``scheduler=None``: a local :class:`ProcessPoolExecutor` with ``max_workers``
      processes (default: the usable CPUs). ``max_workers=1`` runs in this process,
      without a pool (handy for profiling and for a baseline).
    - ``scheduler="tcp://host:port"``: ``dask.distributed.Client(scheduler)``;
      ``fn`` and the items are shipped to the cluster's workers. A
      ``distributed.LocalCluster`` object or a ``Client`` is accepted too.

    ``fn`` and the items must be picklable (module-level functions, plain data).
    Each call must be deterministic in its item for the result to be independent of
    the executor: no shared random state, seed from the item. A progress bar with
    ETA (tqdm) goes to stderr when ``progress`` is true. The first exception raised by
    any call is re-raised here, after the remaining work is cancelled.
    """
    items = list(items)
    n = len(items)
    if n == 0:
        return []
    bar = _progress_bar(n, description, progress)
    try:
        if scheduler is not None:
            return _execute_dask(fn, items, scheduler, bar)
        workers = min(max_workers or default_workers(), n)
        if workers <= 1:
            out = []
            for item in items:
                out.append(fn(item))
                if bar is not None:
                    bar.update(1)
            return out
        return _execute_pool(fn, items, workers, bar)
    finally:
        if bar is not None:
            bar.close()


def _execute_pool(fn, items: Sequence[Any], workers: int, bar) -> list:
    results: list[Any] = [None] * len(items)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(fn, item): i for i, item in enumerate(items)}
        try:
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                if bar is not None:
                    bar.update(1)
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return results


def _execute_dask(fn, items: Sequence[Any], scheduler: Any, bar) -> list:
    from dask.distributed import Client
    from dask.distributed import as_completed as dask_as_completed

    own_client = not isinstance(scheduler, Client)
    client = Client(scheduler) if own_client else scheduler
    try:
        # pure=False: every item is a distinct run even if two items compare equal.
        futures = client.map(fn, items, pure=False)
        index = {future.key: i for i, future in enumerate(futures)}
        results: list[Any] = [None] * len(items)
        try:
            for future in dask_as_completed(futures):
                results[index[future.key]] = future.result()
                if bar is not None:
                    bar.update(1)
        except BaseException:
            client.cancel(futures)
            raise
        return results
    finally:
        if own_client:
            client.close()


def execute_batched(
    fn: Callable[[list], list],
    items: Iterable[Any],
    *,
    batch_size: int = BATCH_RUNS,
    scheduler: str | None = None,
    max_workers: int | None = None,
    progress: bool = True,
    description: str = "",
) -> list:
    """:func:`execute` over contiguous chunks of ``items`` (at most ``batch_size``, spread
    evenly over the workers): ``fn`` takes a chunk and returns one result per item; the
    results come back flat, in the order of ``items``."""
    items = list(items)
    workers = 1 if max_workers == 1 else (max_workers or default_workers())
    size = max(1, min(batch_size, math.ceil(len(items) / workers)))
    chunks = [items[i : i + size] for i in range(0, len(items), size)]
    parts = execute(fn, chunks, scheduler=scheduler, max_workers=max_workers,
                    progress=progress, description=description)  # fmt: skip
    return [result for part in parts for result in part]
