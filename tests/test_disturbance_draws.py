"""The compiled draws of the uniform disturbance models are numpy's numbers, bit for bit."""

import numpy as np
import pytest

from fcu.config import DisturbanceConfig
from fcu.core import compiling
from fcu.core.disturbance import BLOCK, DRAWS, Disturbance


def _blocks(cfg: DisturbanceConfig, compiled: bool, refills: int = 3) -> np.ndarray:
    kernels = DRAWS.kernels
    try:
        if not compiled:
            DRAWS.kernels = DRAWS.interpreted  # what runs until the kernel is compiled: numpy's draws
        d = Disturbance(cfg, seed=7, dt=1e-3)
        blocks = [d.block.copy()]
        for _ in range(refills - 1):
            d.refill()
            blocks.append(d.block.copy())
        return np.concatenate(blocks)
    finally:
        DRAWS.kernels = kernels


@pytest.mark.parametrize(("model", "terms", "bias"), [
    ("literal", 10, 0.0), ("literal", 10, -0.5), ("zero_mean_uniform", 10, 0.25), ("literal", 1, 0.0),
    ("literal", 7, 0.0), ("literal", 8, 0.0), ("literal", 37, 0.0), ("zero_mean_uniform", 300, 0.0),
])
def test_compiled_draws_are_numpys(model, terms, bias):
    compiling.compile_kernel(DRAWS)
    cfg = DisturbanceConfig(model=model, terms=terms, bias_m_s2=bias, position_scale_m_s2=0.3)
    ours, numpys = _blocks(cfg, compiled=True), _blocks(cfg, compiled=False)
    assert ours.shape == (3 * BLOCK, 9)
    assert np.array_equal(ours, numpys)


def test_the_stream_goes_on_across_the_switch_to_the_compiled_draws():
    compiling.compile_kernel(DRAWS)
    cfg = DisturbanceConfig()
    numpys = _blocks(cfg, compiled=False)
    kernels = DRAWS.kernels
    DRAWS.kernels = DRAWS.interpreted
    d = Disturbance(cfg, seed=7, dt=1e-3)
    first = d.block.copy()
    DRAWS.kernels = kernels  # compiled from here on, as when a background compile finishes mid-flight
    d.refill()
    second = d.block.copy()
    d.refill()
    assert np.array_equal(np.concatenate([first, second, d.block]), numpys)
