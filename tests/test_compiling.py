"""The kernels' background compile: until the compiled kernels are ready their callers run the same
functions interpreted, then the compiled ones, with the same results."""

import threading
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import float64

from fcu.core import compiling


class _Kernels(NamedTuple):
    affine: Callable


def _affine(x: np.ndarray, k: float) -> np.ndarray:
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = k * x[i] + 1.0
    return out


def test_a_background_compile_leaves_the_interpreted_kernel_in_place_until_the_compiled_one_is_ready():
    release = threading.Event()

    def signatures() -> tuple:
        # asked for on the compiling thread: holding it here holds the compile mid-way, as a long one would be
        assert release.wait(30.0), "the test never released the compile"
        return ((float64[:], float64),)

    kernels = compiling.KernelSet("affine", _Kernels(_affine), signatures)
    x = np.linspace(-1.0, 1.0, 7)
    assert compiling.compile_kernel(kernels, wait=False) is False
    assert not kernels.ready and kernels.kernels is kernels.interpreted
    interpreted = kernels.kernels.affine(x, 3.0)
    release.set()
    assert compiling.compile_kernel(kernels) is True  # waits for the compile begun above, starts no other
    assert kernels.ready and kernels.kernels.affine is not _affine
    assert np.array_equal(kernels.kernels.affine(x, 3.0), interpreted)
    assert np.array_equal(interpreted, 3.0 * x + 1.0)
