"""Backends: every item's result comes back once, with its index, in-process, from local
worker processes and from Ray; a missing Ray or a bad flag is a one-line user error."""

from __future__ import annotations

import math
import sys

import pytest

from glovesim.backends import LocalBackend, make_backend
from glovesim.errors import GlovesimError

ITEMS = list(range(12))


@pytest.mark.parametrize("workers", [1, 2])
def test_local_backends_return_every_result_once(workers: int) -> None:
    with make_backend("local", workers) as backend:
        results = dict(backend.imap(math.factorial, iter(ITEMS)))
        assert backend.parallelism == workers
    assert results == {i: math.factorial(i) for i in ITEMS}


def test_ray_backend_returns_every_result_once() -> None:
    pytest.importorskip("ray")
    with make_backend("ray", 2) as backend:
        results = dict(backend.imap(math.factorial, ITEMS))
    assert results == {i: math.factorial(i) for i in ITEMS}


def test_without_ray_the_ray_backend_is_a_user_error(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    with pytest.raises(GlovesimError, match="pip install"):
        make_backend("ray")


def test_bad_backend_flags_are_user_errors() -> None:
    with pytest.raises(GlovesimError, match="--workers"):
        LocalBackend(0)
    with pytest.raises(GlovesimError, match="--backend"):
        make_backend("dask")
    with pytest.raises(GlovesimError, match="--address"):
        make_backend("local", address="auto")


def test_a_worker_error_reaches_the_caller() -> None:
    with make_backend("local", 2) as backend, pytest.raises(ValueError):
        list(backend.imap(math.factorial, [3, -1, 4]))
