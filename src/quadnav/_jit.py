"""The one place where numba compilation options live.

Every compiled kernel in quadnav is decorated with :func:`njit` from this module, so that
caching, fast-math and error-model choices are made once and consistently.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])

#: Options shared by every kernel. ``cache=True`` keeps the cold-start cost (~2.5 s per
#: module) to the first run after an install; ``fastmath`` stays off so kernels match their
#: numpy references bit for bit where the reference is written the same way; ``nogil`` lets
#: callers run kernels from worker threads.
JIT_OPTIONS: dict[str, Any] = {
    "cache": os.environ.get("QUADNAV_JIT_CACHE", "1") != "0",
    "nogil": True,
    "fastmath": False,
    "error_model": "numpy",
}

_WARMUPS: list[Callable[[], None]] = []


def njit(*args: Any, **kwargs: Any) -> Any:
    """``numba.njit`` with quadnav's options (keyword arguments override them)."""
    options = {**JIT_OPTIONS, **kwargs}
    if args and callable(args[0]) and len(args) == 1:
        return numba.njit(**options)(args[0])
    return numba.njit(*args, **options)


def register_warmup(fn: F) -> F:
    """Register a no-argument function that calls kernels on tiny inputs to compile them."""
    _WARMUPS.append(fn)
    return fn


def warmup() -> int:
    """Run every registered warm-up (compiles or loads cached kernels); return how many ran."""
    for fn in _WARMUPS:
        fn()
    return len(_WARMUPS)
