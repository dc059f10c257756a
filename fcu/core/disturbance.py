"""The paper's bounded disturbances d_p (m/s², world NWU) and d_Θ (rad/s²), redrawn every plant step,
and the wind w (m/s, world NWU): the mean wind plus Dryden turbulence (:mod:`fcu.core.wind`).

The literal reading (EQUATIONS A2) is MATLAB's ``0.1*sum(rand(10,1))`` per axis: mean 0.5 m/s²,
range [0, 1].  ``bias_m_s2`` is added to every axis of d_p.  Draws come from
``numpy.random.default_rng(seed)`` in fixed blocks, so a seed gives the same sequence whatever the
run length.  The turbulence has its own stream, seeded by the same seed, so adding wind leaves d_p
and d_Θ as they were.

The uniform models' blocks are the bulk of an offline run's draws (60 numbers per step for the
literal one), so once the :data:`DRAWS` kernel is compiled they are drawn by it: the generator's
own PCG64 stepped on its state and summed in numpy's pairwise order, the very numbers of
``rng.random(shape).sum(axis=2)`` without its temporaries and its slow reduction over a short axis
(``tests/test_disturbance_draws.py`` compares them bit for bit).  Until then, for the Gaussian
model and for sums of more than 128 terms (where numpy's sum splits in halves), numpy draws them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numba
import numpy as np
from numba.extending import register_jitable

from fcu.config import DisturbanceConfig
from fcu.core.compiling import KernelSet, cache_key, register
from fcu.core.wind import DrydenTurbulence, dryden_parameters

BLOCK = 1024  # samples drawn at a time (the stream is the same for any block size)
COLUMNS = 9  # of a sample: d_p (3), d_Θ (3), w (3)
_WIND_STREAM = 1  # the turbulence's generator: default_rng([seed, _WIND_STREAM])

# numpy's PCG64 (XSL-RR 128/64): state ← state·M + increment (mod 2^128), then the output of the new
# state.  One stream is a chain of dependent 128-bit multiplies; four interleaved chains, each four
# draws apart (state ← state·M⁴ + increment·(M³ + M² + M + 1)), give the same sequence at about twice
# the rate.
_M = (2549297995355413924 << 64) + 4865540595714422341
_MOD = 1 << 128
_M_INVERSE = pow(_M, -1, _MOD)
_LOW32, _U32, _U11, _U58, _U63, _U64 = (np.uint64(0xFFFFFFFF), np.uint64(32), np.uint64(11), np.uint64(58),
                                        np.uint64(63), np.uint64(64))
_MASK64 = (1 << 64) - 1
_CHAINS = 4
_CHUNK_ROWS = 64  # rows drawn at a time: 64·6·terms draws, a multiple of _CHAINS
_PAIRWISE_BLOCK = 128  # numpy's PW_BLOCKSIZE: its pairwise sum adds up to this many in 8 running sums


def _halves(x: int) -> tuple[int, int]:
    return x >> 64, x & _MASK64


@register_jitable
def _mul_hi(a, b):  # noqa: ANN001, ANN202
    """The high 64 bits of the 128-bit product of two uint64."""
    a0, a1, b0, b1 = a & _LOW32, a >> _U32, b & _LOW32, b >> _U32
    p00, p01, p10 = a0 * b0, a0 * b1, a1 * b0
    middle = (p00 >> _U32) + (p10 & _LOW32) + (p01 & _LOW32)
    return a1 * b1 + (p10 >> _U32) + (p01 >> _U32) + (middle >> _U32)


@register_jitable
def _jump(hi, lo, m_hi, m_lo, c_hi, c_lo):  # noqa: ANN001, ANN202
    """A state four draws on: (hi, lo)·M⁴ + c₄ (mod 2^128)."""
    new_lo = lo * m_lo
    new_hi = _mul_hi(lo, m_lo) + lo * m_hi + hi * m_lo
    lo = new_lo + c_lo
    return new_hi + c_hi + (np.uint64(1) if lo < new_lo else np.uint64(0)), lo


@register_jitable
def _double(hi, lo):  # noqa: ANN001, ANN202
    """numpy's ``random()`` of a PCG64 state: the XSL-RR output's top 53 bits over 2^53."""
    x, rot = hi ^ lo, hi >> _U58
    out = (x >> rot) | (x << ((_U64 - rot) & _U63))
    return (out >> _U11) * (1.0 / 9007199254740992.0)


@register_jitable
def _fill(chains, jump, draws, n):  # noqa: ANN001, ANN202
    """The stream's next n draws (a multiple of 4) into draws[:n]; ``chains`` (4, 2) holds the states of
    the last four draws, in order (the last one is the generator's state); ``jump`` = (M⁴ hi, lo, c₄ hi, lo)."""
    h0, l0, h1, l1 = chains[0, 0], chains[0, 1], chains[1, 0], chains[1, 1]
    h2, l2, h3, l3 = chains[2, 0], chains[2, 1], chains[3, 0], chains[3, 1]
    m_hi, m_lo, c_hi, c_lo = jump[0], jump[1], jump[2], jump[3]
    for i in range(0, n, 4):
        h0, l0 = _jump(h0, l0, m_hi, m_lo, c_hi, c_lo)
        h1, l1 = _jump(h1, l1, m_hi, m_lo, c_hi, c_lo)
        h2, l2 = _jump(h2, l2, m_hi, m_lo, c_hi, c_lo)
        h3, l3 = _jump(h3, l3, m_hi, m_lo, c_hi, c_lo)
        draws[i], draws[i + 1] = _double(h0, l0), _double(h1, l1)
        draws[i + 2], draws[i + 3] = _double(h2, l2), _double(h3, l3)
    chains[0, 0], chains[0, 1], chains[1, 0], chains[1, 1] = h0, l0, h1, l1
    chains[2, 0], chains[2, 1], chains[3, 0], chains[3, 1] = h2, l2, h3, l3


@register_jitable
def _pairwise_sum(a, start, n):  # noqa: ANN001, ANN202
    """numpy's sum of a[start:start + n] for n <= _PAIRWISE_BLOCK (``pairwise_sum_DOUBLE``): the same
    additions in the same order."""
    if n < 8:
        total = 0.0
        for i in range(start, start + n):
            total += a[i]
        return total
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    whole = start + n - n % 8
    for i in range(start + 8, whole, 8):
        r0, r1, r2, r3 = r0 + a[i], r1 + a[i + 1], r2 + a[i + 2], r3 + a[i + 3]
        r4, r5, r6, r7 = r4 + a[i + 4], r5 + a[i + 5], r6 + a[i + 6], r7 + a[i + 7]
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for i in range(whole, start + n):
        total += a[i]
    return total


class Draws(NamedTuple):
    uniform: Callable


def _make_kernels() -> Draws:
    """The kernel as a Python function, closed over its cache key (see :mod:`fcu.core.compiling`)."""
    sources = None  # set below, before the first compile

    def uniform_sums(chains, jump, out, scale, offset, bias, terms):  # noqa: ANN001, ANN202
        """out[k, j] = (Σ of ``terms`` draws − offset)·scale[j] (+ bias on the first three columns),
        drawing row by row, column by column, as ``rng.random((rows, columns, terms))`` does
        (rows a multiple of _CHUNK_ROWS, ``terms`` <= _PAIRWISE_BLOCK; ``chains``: see :func:`_fill`)."""
        sources  # noqa: B018 - the closure variable that keys the compile cache, see above
        columns = out.shape[1]
        draws = np.empty(_CHUNK_ROWS * columns * terms)
        for k0 in range(0, out.shape[0], _CHUNK_ROWS):
            _fill(chains, jump, draws, draws.shape[0])
            d = 0
            for k in range(k0, k0 + _CHUNK_ROWS):
                for j in range(columns):
                    out[k, j] = (_pairwise_sum(draws, d, terms) - offset) * scale[j]
                    if bias != 0.0 and j < 3:
                        out[k, j] += bias
                    d += terms

    sources = cache_key(uniform_sums)
    return Draws(uniform_sums)


def _signatures() -> Draws:
    f8 = numba.float64
    return Draws((numba.uint64[:, ::1], numba.uint64[::1], f8[:, :], f8[::1], f8, f8, numba.int64),)


DRAWS = register(KernelSet("disturbance draws", _make_kernels(), _signatures))


class Disturbance:
    """Sequence of (d_px, d_py, d_pz, d_φ, d_θ, d_ψ, w_x, w_y, w_z), one per plant step of ``dt`` s.

    ``block`` (BLOCK x COLUMNS) holds the samples of the next BLOCK steps, drawn at construction and
    by each :meth:`refill`; the flight core's kernel reads it row by row (it may be the vehicle's
    rows of a batch).  :meth:`next` returns d_p and d_Θ one step at a time, refilling as needed.
    """

    def __init__(self, cfg: DisturbanceConfig, seed: int | None = None, block: np.ndarray | None = None, *,
                 dt: float) -> None:
        self.cfg = cfg
        seed = cfg.seed if seed is None else seed
        self._rng = np.random.default_rng(seed)
        self._scale = np.array([cfg.position_scale_m_s2] * 3 + [cfg.attitude_scale_rad_s2] * 3)
        self.block = np.zeros((BLOCK, COLUMNS)) if block is None else block
        wind = cfg.wind
        self._turbulence = None
        if wind.turbulence == "dryden":
            speed = math.hypot(*wind.mean_m_s[:2]) if wind.speed_at_6m_m_s is None else wind.speed_at_6m_m_s
            params = dryden_parameters(wind.altitude_m, speed, math.sqrt(sum(v * v for v in wind.mean_m_s)))
            heading = math.atan2(wind.mean_m_s[1], wind.mean_m_s[0])
            self._turbulence = DrydenTurbulence(params, heading, dt, np.random.default_rng([seed, _WIND_STREAM]))
        self._index = 0
        self._jump: np.ndarray | None = None  # the chains' step, from the generator's increment
        self.refill()

    def refill(self) -> None:
        """Draw the next BLOCK samples into ``block`` (model "none": zeros but the bias, drawing nothing)."""
        cfg = self.cfg
        self._index = 0
        self.block[:, 6:9] = cfg.wind.mean_m_s
        if self._turbulence is not None:
            self.block[:, 6:9] += self._turbulence.sample(BLOCK)
        if cfg.model == "none":
            self.block[:, :6] = 0.0
            self.block[:, :3] = cfg.bias_m_s2
            return
        offset = 0.5 * cfg.terms if cfg.model == "zero_mean_uniform" else 0.0
        # interpreted, the kernel's draws would cost a microsecond each: numpy's are the same numbers
        if cfg.model != "gaussian" and cfg.terms <= _PAIRWISE_BLOCK and DRAWS.native:
            self._uniform_sums(offset)
            return
        shape = (BLOCK, 6, cfg.terms)
        if cfg.model == "gaussian":
            sums = self._rng.standard_normal(shape).sum(axis=2)
        else:
            sums = self._rng.random(shape).sum(axis=2)
            if offset:
                sums -= offset
        np.multiply(sums, self._scale, out=self.block[:, :6])
        if cfg.bias_m_s2:
            self.block[:, :3] += cfg.bias_m_s2

    def _uniform_sums(self, offset: float) -> None:
        """The uniform models' block by the compiled kernel, on the generator's own state (which moves
        on as numpy's draws would have moved it)."""
        bit_generator = self._rng.bit_generator
        saved = bit_generator.state
        if saved["bit_generator"] != "PCG64":
            raise TypeError(f"the disturbance draws expect numpy's PCG64, not {saved['bit_generator']}")
        state, increment = saved["state"]["state"], saved["state"]["inc"]
        if self._jump is None:
            m = pow(_M, _CHAINS, _MOD)
            c = increment * sum(pow(_M, i, _MOD) for i in range(_CHAINS)) % _MOD
            self._jump = np.array([*_halves(m), *_halves(c)], dtype=np.uint64)
        # the chains start at the states of the last four draws: the generator's and the three before it
        states = [state]
        for _ in range(_CHAINS - 1):
            states.insert(0, (states[0] - increment) * _M_INVERSE % _MOD)
        chains = np.array([_halves(x) for x in states], dtype=np.uint64)
        DRAWS.kernels.uniform(chains, self._jump, self.block[:, :6], self._scale, offset, float(self.cfg.bias_m_s2),
                              self.cfg.terms)
        saved["state"]["state"] = (int(chains[-1, 0]) << 64) | int(chains[-1, 1])
        bit_generator.state = saved
    def next(self) -> tuple[float, ...]:
        if self._index >= BLOCK:
            self.refill()
        self._index += 1
        return tuple(self.block[self._index - 1, :6].tolist())
