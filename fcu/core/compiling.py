"""The compiled kernels' machinery: numba's on-disk cache keyed by every source involved, a
background compile while the same kernels run interpreted, and direct calls of the compiled code.

A module defines its kernels as plain Python functions (what they call is ``register_jitable``, so
numba compiles it into them and the interpreted kernels run it as Python, with the same results)
inside a factory, which closes them over ``cache_key(...)`` of themselves: numba checks only the
defining file for changes and puts closure variables in its cache key, so an edit in any module
involved recompiles.  It then registers them as a :class:`KernelSet`; :func:`compile_kernel`
gets every registered set ready.
"""

from __future__ import annotations

import hashlib
import sys
import threading
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

from numba import njit
from numba.core.dispatcher import Dispatcher


def kernel_sources(fn: Callable, seen: set | None = None) -> set[str]:
    """The source files of ``fn`` and of every fcu function it calls, recursively."""
    seen = set() if seen is None else seen
    files = {fn.__code__.co_filename}
    for name in fn.__code__.co_names:
        obj = fn.__globals__.get(name)
        if isinstance(obj, types.ModuleType) and obj.__name__.startswith("fcu."):
            files.add(obj.__file__)
        elif isinstance(obj, types.FunctionType) and obj.__module__.startswith("fcu.") and obj not in seen:
            seen.add(obj)
            files |= kernel_sources(obj, seen)
    return files


def cache_key(*functions: Callable) -> str:
    """A hash of the kernels' source files and of the numbers their modules hold at import: numba
    freezes global constants into the machine code, and slot numbers are computed from layouts."""
    files: set[str] = set()
    for fn in functions:
        files |= kernel_sources(fn)
    digest = hashlib.sha256()
    modules = {Path(m.__file__).resolve(): m for m in list(sys.modules.values())
               if getattr(m, "__name__", "").startswith("fcu.") and getattr(m, "__file__", None)}
    for path in sorted(files):
        digest.update(Path(path).read_bytes())
        module = modules.get(Path(path).resolve())
        if module is not None:
            numbers = sorted((k, v) for k, v in vars(module).items() if type(v) in (int, float, bool))
            digest.update(repr(numbers).encode())
    return digest.hexdigest()


class KernelSet:
    """Kernels compiled together: ``kernels`` is what callers call (the ``interpreted`` functions
    until :meth:`compile` has run, then the compiled entry points), a named tuple like
    ``interpreted``; ``signatures()`` gives each kernel's argument types."""

    def __init__(self, name: str, interpreted: NamedTuple, signatures: Callable[[], tuple]) -> None:
        self.name = name
        self.interpreted = interpreted
        self.compiled = type(interpreted)(*(njit(cache=True)(fn) for fn in interpreted))
        self.kernels: Any = interpreted
        self._signatures = signatures

    @property
    def ready(self) -> bool:
        return self.kernels is not self.interpreted

    @property
    def native(self) -> bool:
        """Ready as machine code (under NUMBA_DISABLE_JIT the "compiled" kernels are the Python ones)."""
        return self.ready and isinstance(self.compiled[0], Dispatcher)

    def cached(self) -> bool:
        """numba's on-disk cache holds every kernel of the set for these sources."""
        if not isinstance(self.compiled[0], Dispatcher):
            return True  # NUMBA_DISABLE_JIT: nothing to compile
        try:
            # numba has no public "is it cached" call; its cache looks a kernel up exactly so
            for dispatcher, signature in zip(self.compiled, self._signatures()):
                cache = dispatcher._cache
                if cache._index_key(signature, dispatcher.targetctx.codegen()) not in cache._cache_file._load_index():
                    return False
            return True
        except Exception:  # noqa: BLE001 - numba's internals moved: compile in the background, as before
            return False

    def compile(self) -> None:
        if not isinstance(self.compiled[0], Dispatcher):  # under NUMBA_DISABLE_JIT
            self.kernels = self.compiled
            return
        # The compiled specialisations are called directly, which skips the dispatcher's type
        # resolution: for a named tuple of arrays that costs more than one vehicle's step itself.
        # Callers build every array with the very types of the signatures.
        self.kernels = type(self.interpreted)(*(d.compile(sig) for d, sig in zip(self.compiled, self._signatures())))


_sets: list[KernelSet] = []
_threads: dict[KernelSet, threading.Thread] = {}  # the compile of each set, once begun
_errors: dict[KernelSet, BaseException] = {}
_lock = threading.Lock()


def register(kernel_set: KernelSet) -> KernelSet:
    _sets.append(kernel_set)
    return kernel_set


def compile_kernel(*kernel_sets: KernelSet, wait: bool = True) -> bool:
    """Get the given kernel sets (default: every registered one) compiled: loaded from the cache
    (~0.1 s a set), or compiled (tens of seconds of CPU: the first run after a fresh clone or an
    edit of a kernel module).  Returns whether they are ready.

    ``wait=False`` does it in a background thread and returns at once; until a set is ready, its
    callers run the very same kernels interpreted (same results, much slower).  A daemon that must
    answer within a second of starting calls this first; otherwise the first core does it and
    waits.  The compiler needs the GIL often: a loop that sleeps between paced steps leaves it
    enough, one that steps flat out starves it.
    """
    wanted = list(kernel_sets or _sets)
    with _lock:
        for kernel_set in wanted:
            if kernel_set not in _threads:
                thread = threading.Thread(target=_compile, args=(kernel_set,), name=f"fcu-compile-{kernel_set.name}",
                                          daemon=True)
                _threads[kernel_set] = thread
                thread.start()
    if wait:
        for kernel_set in wanted:
            _threads[kernel_set].join()
            if kernel_set in _errors:
                raise _errors[kernel_set]
    return all(s.ready for s in wanted)


def ensure_compiled(kernel_set: KernelSet) -> None:
    """Compile ``kernel_set`` now unless it is ready or its compile has begun (in the background)."""
    if not kernel_set.ready and kernel_set not in _threads:
        compile_kernel(kernel_set)


def kernel_cached(*kernel_sets: KernelSet) -> bool:
    """Whether :func:`compile_kernel` of these sets (default: every registered one) will be quick:
    numba's on-disk cache holds their kernels for these sources."""
    return all(s.ready or s.cached() for s in (kernel_sets or _sets))


def _compile(kernel_set: KernelSet) -> None:
    try:
        kernel_set.compile()
    except BaseException as err:  # noqa: BLE001 - kept for compile_kernel(wait=True) to raise
        _errors[kernel_set] = err
