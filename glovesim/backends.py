"""Where the runs of a grid execute: this process, local worker processes, or Ray tasks.

A backend maps a picklable top-level function over picklable items and yields the results as
they finish (completion order, each with the index of its item), keeping at most a window of
items in flight: a grid of any size holds bounded memory, and a kill loses only what was in
flight. The function's result must not depend on which process runs it.

- "local", workers = 1: in this process (no start-up cost, the plainest traceback).
- "local", workers > 1: concurrent.futures.ProcessPoolExecutor with the spawn context (MuJoCo
  and fork() do not mix safely).
- "ray": Ray tasks, on a local Ray started here (`ray.init()`) or on a running cluster
  (`address`), whose nodes must have glovesim installed. Ray is an optional extra
  (`pip install glovesim[ray]`).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from glovesim.errors import GlovesimError
from glovesim.limits import check_count

__all__ = ["BACKENDS", "Backend", "LocalBackend", "RayBackend", "make_backend"]

BACKENDS: tuple[str, ...] = ("local", "ray")
# Items in flight per worker: enough to keep a worker busy while its last result travels back.
_WINDOW_PER_WORKER = 2
MAX_WORKERS = 256


class Backend:
    """A context manager: `with make_backend(...) as backend: backend.imap(fn, items)`."""

    name = "backend"

    @property
    def parallelism(self) -> int:
        raise NotImplementedError

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release workers (idempotent)."""

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        """(index, fn(item)) for every item, in completion order."""
        raise NotImplementedError

    def warm_up(self) -> None:
        """Start every worker and import the simulation in it now, so that what is timed or
        run next pays no start-up (benchmarks/evaluate.py)."""
        for _ in self.imap(_warm_worker, range(2 * self.parallelism)):
            pass


class LocalBackend(Backend):
    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        workers = (os.cpu_count() or 1) if workers is None else workers
        check_count(workers, "--workers", high=MAX_WORKERS)
        self.workers = workers
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None

    @property
    def parallelism(self) -> int:
        return self.workers

    def _executor(self) -> concurrent.futures.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn")
            )
        return self._pool

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        if self.workers == 1:
            for index, item in enumerate(items):
                yield index, fn(item)
            return
        pool = self._executor()

        def first_done(futures: list[concurrent.futures.Future]) -> Iterable[Any]:
            done, _ = concurrent.futures.wait(
                futures, return_when=concurrent.futures.FIRST_COMPLETED
            )
            return done

        yield from _windowed(
            items,
            _WINDOW_PER_WORKER * self.workers,
            submit=lambda item: pool.submit(fn, item),
            first_done=first_done,
            result=lambda future: future.result(),
            cancel=lambda future: future.cancel(),
        )


class RayBackend(Backend):
    name = "ray"

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise GlovesimError(
                "--backend ray needs Ray: pip install 'glovesim[ray]' (or pip install ray)"
            ) from None
        if workers is not None:
            check_count(workers, "--workers", high=MAX_WORKERS)
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            options: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": "ERROR",
            }
            if address is None:
                # A local Ray of `workers` CPUs (default: the machine's).
                options["num_cpus"] = workers or os.cpu_count() or 1
            try:
                ray.init(address=address, **options)
            except (ConnectionError, ValueError, RuntimeError) as error:
                raise GlovesimError(
                    f"cannot start or reach Ray ({address or 'local'}): {error}"
                ) from None
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = max(1, min(cpus, workers) if workers else cpus)
        # On a cluster, --workers caps the tasks at once; a local Ray has only its own CPUs.
        self._window = self.workers if (address and workers) else _WINDOW_PER_WORKER * self.workers

    @property
    def parallelism(self) -> int:
        return self.workers

    def close(self) -> None:
        if self._started:
            self._ray.shutdown()
            self._started = False

    def imap(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        ray = self._ray
        task = ray.remote(num_cpus=1)(_apply)
        yield from _windowed(
            items,
            self._window,
            submit=lambda item: task.remote(fn, item),
            first_done=lambda refs: ray.wait(refs, num_returns=1)[0],
            result=ray.get,
            cancel=lambda ref: ray.cancel(ref, force=True),
        )


def _windowed(
    items: Iterable[Any],
    window: int,
    *,
    submit: Callable[[Any], Any],
    first_done: Callable[[list[Any]], Iterable[Any]],
    result: Callable[[Any], Any],
    cancel: Callable[[Any], Any],
) -> Iterator[tuple[int, Any]]:
    """(index, result) of every item, at most `window` submitted and unfinished at a time;
    what is still pending when the caller stops (an error, a closed generator) is cancelled."""
    pending: dict[Any, int] = {}
    source = enumerate(items)
    try:
        while True:
            for index, item in source:
                pending[submit(item)] = index
                if len(pending) >= window:
                    break
            if not pending:
                return
            for handle in first_done(list(pending)):
                yield pending.pop(handle), result(handle)
    finally:
        for handle in pending:
            cancel(handle)


def _warm_worker(_: int) -> None:
    import time

    from glovesim.sim.hand import build_scene

    build_scene()
    # Stay busy a moment so that the next item goes to another worker.
    time.sleep(0.1)


def _apply(fn: Callable[[Any], Any], item: Any) -> Any:
    """fn(item), as a Ray task (Ray wants a Python function; fn may be a builtin)."""
    return fn(item)


def make_backend(name: str, workers: int | None = None, address: str | None = None) -> Backend:
    """A backend by name (BACKENDS); `address` only with "ray"."""
    if name not in BACKENDS:
        raise GlovesimError(f"--backend must be one of {', '.join(BACKENDS)}, not '{name}'")
    if name == "ray":
        return RayBackend(address, workers)
    if address is not None:
        raise GlovesimError("--address names a Ray cluster; it needs --backend ray")
    return LocalBackend(workers)
