"""The paper's bounded disturbances d_p (m/s², world NWU) and d_Θ (rad/s²), redrawn every plant step.

The literal reading (EQUATIONS A2) is MATLAB's ``0.1*sum(rand(10,1))`` per axis: mean 0.5 m/s²,
range [0, 1].  Draws come from ``numpy.random.default_rng(seed)`` in fixed blocks, so a seed gives
the same sequence whatever the run length, at a fraction of a microsecond per step.
"""

from __future__ import annotations

import numpy as np

from fcu.config import DisturbanceConfig

_BLOCK = 4096


class Disturbance:
    """Iterator of (d_px, d_py, d_pz, d_φ, d_θ, d_ψ), one 6-tuple per plant step."""

    def __init__(self, cfg: DisturbanceConfig, seed: int | None = None) -> None:
        self.cfg = cfg
        self._rng = np.random.default_rng(cfg.seed if seed is None else seed)
        self._scale = np.array([cfg.position_scale_m_s2] * 3 + [cfg.attitude_scale_rad_s2] * 3)
        self._block: list[tuple[float, ...]] = []
        self._index = 0
        self._zero = (0.0,) * 6

    def _draw(self) -> None:
        cfg = self.cfg
        shape = (_BLOCK, 6, cfg.terms)
        if cfg.model == "gaussian":
            sums = self._rng.standard_normal(shape).sum(axis=2)
        else:
            sums = self._rng.random(shape).sum(axis=2)
            if cfg.model == "zero_mean_uniform":
                sums -= 0.5 * cfg.terms
        self._block = [tuple(row) for row in (sums * self._scale).tolist()]
        self._index = 0

    def next(self) -> tuple[float, ...]:
        if self.cfg.model == "none":
            return self._zero
        if self._index >= len(self._block):
            self._draw()
        sample = self._block[self._index]
        self._index += 1
        return sample
