"""Model-heavy functions compiled by Numba from the same Python source the reference path runs:
the control core's (the LTR rollout, the linearisation, the MPC's QP values, the wheels'
reference speeds) and the plant emulator's (one integration step of the body and its tyres).

Functions marked :func:`kernel_part` (the tyre formulas, the model's derivatives, the steering
profile) are plain Python functions: called from Python they are the reference path, the one
the tests compare against. :func:`compile_kernel` registers them with Numba (``register_jitable``:
compiled inline where compiled code calls them) and compiles the kernel itself. Numba is
imported only then, so a process that never asks for a compiled kernel never loads it.

Compiling happens once per process, when a controller or a plant body that wants the kernel
is built (the daemon does that before it tells systemd READY=1, the plant before it opens the
bus, so the compile never lands in a tick or a step).
Where it cannot (Numba absent, or no executable memory: systemd's MemoryDenyWriteExecute=,
SELinux's execmem) :class:`KernelUnavailable` says why, once per process, and the caller runs
the Python source: the same results, only slower. The machine code is cached on disk (about
13 s to compile on the `python` machine kind, 10 of them the MPC's QP values, whose array
assignments Numba is slow to compile; 0.5 s to load) under a directory named
by a hash of the source of every module with a part of the kernel's package (``fwid.daemon``,
``fwid.plant_emulator``) and the Numba and Python versions: Numba's own cache tracks only the
kernel's file, and a changed tyre formula must not run stale code. The cache root is
``$FWID_KERNEL_CACHE``, else systemd's ``$CACHE_DIRECTORY``, else ``$XDG_CACHE_HOME`` or
``~/.cache``; where it cannot be written Numba compiles in memory and warns.
"""

from __future__ import annotations

import enum
import hashlib
import inspect
import logging
import os
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])


class Kernel(enum.Enum):
    """How the model-heavy functions run (``kernel`` in config/controller.yaml and in
    config/plant.yaml)."""

    PYTHON = "python"       # the plain Python source: the reference
    COMPILED = "compiled"   # the same source compiled by Numba


_PARTS: list[Callable[..., Any]] = []
_COMPILED: dict[Callable[..., Any], Callable[..., Any]] = {}
_FAILED: dict[Callable[..., Any], str] = {}
_LOCK = threading.Lock()
_REGISTERED: set[Callable[..., Any]] = set()


def kernel_part(fn: F) -> F:
    """Mark ``fn`` as callable from a compiled kernel; it stays the plain Python function."""
    _PARTS.append(fn)
    return fn


class KernelUnavailable(RuntimeError):
    """The kernel cannot be compiled in this process; the message says why."""


def compile_kernel(fn: F, *example: Any) -> F:
    """``fn`` compiled with Numba (nopython mode, no fast-math: IEEE results) for the types of
    ``example`` (its arguments, run once), once per process; KernelUnavailable if it cannot
    be (then again at once on every later call)."""
    with _LOCK:
        if fn in _FAILED:
            raise KernelUnavailable(_FAILED[fn])
        if fn not in _COMPILED:
            try:
                compiled = _compile(fn)
                compiled(*example)
            except Exception as exc:   # ImportError, or PermissionError from LLVM's mmap
                _FAILED[fn] = f"{type(exc).__name__}: {exc}"
                raise KernelUnavailable(_FAILED[fn]) from exc
            _COMPILED[fn] = compiled
        return _COMPILED[fn]   # type: ignore[return-value]


def select(kernel: Kernel, fn: F, *example: Any) -> tuple[F, str | None]:
    """(``fn`` as ``kernel`` asks, None), or (``fn`` itself, why) where it cannot be compiled."""
    if kernel is Kernel.PYTHON:
        return fn, None
    try:
        return compile_kernel(fn, *example), None
    except KernelUnavailable as exc:
        return fn, str(exc)


def log_kernel(log: logging.Logger, kernel: Kernel, unavailable: str | None) -> None:
    """Which kernel runs, and why not the compiled one where it was asked for."""
    if unavailable is not None:
        log.warning("kernel: the Python source (same results, slower): the compiled kernel "
                    "is unavailable here: %s", unavailable)
    else:
        log.info("kernel: %s", kernel.value)


def entry_point(compiled: F) -> F:
    """The machine code of a kernel compiled for one signature, called without the dispatcher's
    type resolution (about 2.5 us a call for a tuple of 60 floats, 0.6 us without). The caller
    must pass arguments of exactly the types of :func:`compile_kernel`'s example."""
    (signature,) = compiled.signatures   # type: ignore[attr-defined]
    return compiled.overloads[signature].entry_point   # type: ignore[attr-defined]


def _compile(fn: Callable[..., Any]) -> Callable[..., Any]:
    import numba
    from numba.extending import register_jitable

    for part in _PARTS:   # those of modules imported since the last compile, too
        if part not in _REGISTERED:
            register_jitable(part)
            _REGISTERED.add(part)
    # read when the dispatcher below sets up its cache
    numba.core.config.CACHE_DIR = str(  # type: ignore[attr-defined]
        cache_directory(fn, numba.__version__))
    return numba.njit(cache=True)(fn)


def cache_directory(fn: Callable[..., Any], numba_version: str) -> Path:
    """Where ``fn``'s machine code is cached: a directory per version of its sources (the
    parts of its own package: a kernel calls no other's)."""
    digest = hashlib.sha256(f"{numba_version} {sys.version}".encode())
    package = _package(fn)
    modules = {inspect.getmodule(p) for p in (*_PARTS, fn) if _package(p) == package}
    for source in sorted(inspect.getsource(m) for m in modules if m is not None):
        digest.update(source.encode())   # whole modules: their constants too
    root = (os.environ.get("FWID_KERNEL_CACHE")
            or os.environ.get("CACHE_DIRECTORY", "").split(":")[0]
            or os.environ.get("XDG_CACHE_HOME")
            or Path.home() / ".cache")
    return Path(root) / "fwid-kernels" / digest.hexdigest()[:16]


def _package(fn: Callable[..., Any]) -> str:
    """'fwid.daemon' for fwid.daemon.core.tyre_model's functions, and so on."""
    return ".".join(fn.__module__.split(".")[:2])
