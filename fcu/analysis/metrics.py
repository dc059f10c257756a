"""Tracking metrics of a flight, the same for ``fcu sim --json`` and ``gcs report``.

All inputs are sampled histories in the core frame (NWU, z up); times are relative to the first
sample, so "after 5 s" means five seconds into the segment that was recorded.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

TUBE_RADIUS_M = 0.05
SETTLE_S = 5.0


def tracking_metrics(
    t: np.ndarray,
    position: np.ndarray,
    position_ref: np.ndarray,
    attitude: np.ndarray,
    attitude_ref: np.ndarray,
    inputs: np.ndarray,
) -> dict[str, Any]:
    """Error and effort figures of one run.

    t: (N,) s; position, position_ref: (N, 3) m; attitude, attitude_ref: (N, 3) ZYX Euler rad;
    inputs: (N, 4) U_T (N) and U_φ, U_θ, U_ψ (N·m).  Yaw errors are wrapped to [−π, π).
    """
    acc = TrackingMetrics(1)
    acc.add(t, *(np.asarray(a, float)[:, None] for a in (position, position_ref, attitude, attitude_ref, inputs)))
    return acc.result()[0]


class TrackingMetrics:
    """:func:`tracking_metrics` of n flights at once, fed block by block as they are flown.

    Each :meth:`add` takes the next K samples of every flight: t (K,) s, shared; position and
    position_ref (K, n, 3) m (position_ref may be (K, 1, 3), the same for all); attitude and
    attitude_ref (K, n, 3) rad; inputs (K, n, 4); ``valid`` (K, n), false from the end of a flight
    on (a flight's samples are a prefix: it stopped, the others fly on).  Sums replace the means of
    a whole history, so the figures equal :func:`tracking_metrics` of each flight's samples to
    rounding (1e-15 relative).
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.t0: float | None = None
        self.count = np.zeros(n, dtype=np.int64)
        self.late_count = np.zeros(n, dtype=np.int64)
        self.sq, self.late_sq, self.late_att_sq = np.zeros(n), np.zeros(n), np.zeros(n)
        self.late_axis_sq = np.zeros((n, 3))
        self.late_max = np.full(n, -np.inf)
        self.min_cos_tilt = np.full(n, np.inf)  # the greatest tilt is that of the least cosine
        self.variation = np.zeros((n, 4))
        self.last_u = np.zeros((n, 4))
        self.last_rel = np.zeros(n)
        self.outside_seen = np.zeros(n, dtype=bool)
        self.outside_last = np.zeros(n, dtype=bool)  # the latest sample was outside the tube
        self.tube_rel = np.zeros(n)

    def add(self, t: np.ndarray, position: np.ndarray, position_ref: np.ndarray, attitude: np.ndarray,
            attitude_ref: np.ndarray, inputs: np.ndarray, valid: np.ndarray | None = None) -> None:
        t = np.asarray(t, dtype=float)
        k = t.size
        if k == 0:
            return
        if self.t0 is None:
            self.t0 = float(t[0])
        v = np.ones((k, self.n), dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
        samples = tuple(np.asarray(a, dtype=float) for a in (position, position_ref, attitude, attitude_ref, inputs))
        _accumulate(t - self.t0, samples, v, (self.count, self.late_count), (
            self.sq, self.late_sq, self.late_att_sq, self.late_axis_sq, self.late_max, self.min_cos_tilt,
            self.variation, self.last_u, self.last_rel, self.tube_rel), (self.outside_seen, self.outside_last))

    def result(self) -> list[dict[str, Any]]:
        """The figures of every flight, as :func:`tracking_metrics` returns them."""

        def rms(total: float, count: int) -> float | None:
            return float(np.sqrt(total / count)) if count else None

        out = []
        for i in range(self.n):
            count, late = int(self.count[i]), int(self.late_count[i])
            duration = float(self.last_rel[i]) if count > 1 else 0.0
            variation = self.variation[i] / duration if duration > 0 else np.zeros(4)
            tube = (float(self.tube_rel[i]) if not self.outside_last[i] else None) if self.outside_seen[i] else 0.0
            out.append({
                "duration_s": duration,
                "position_rmse_m": rms(self.sq[i], count),
                "position_rmse_after_5s_m": rms(self.late_sq[i], late),
                "position_rmse_axis_after_5s_m": [rms(self.late_axis_sq[i, j], late) for j in range(3)],
                "max_position_error_after_5s_m": float(self.late_max[i]) if late else None,
                "attitude_rmse_after_5s_rad": rms(self.late_att_sq[i], late),
                "time_into_0p05m_tube_s": tube,
                "thrust_total_variation_N_per_s": float(variation[0]),
                "torque_total_variation_Nm_per_s": [float(x) for x in variation[1:]],
                "max_tilt_deg": math.degrees(math.acos(self.min_cos_tilt[i])) if count else 0.0,
            })
        return out


@njit(cache=True)
def _nan_max(a: float, b: float) -> float:
    """np.maximum: NaN if either is."""
    return a if a != a or a > b else b


@njit(cache=True)
def _accumulate(rel: np.ndarray, samples: tuple, valid: np.ndarray, counts: tuple, sums: tuple, flags: tuple) -> None:
    """One block into the sums of :class:`TrackingMetrics` (its attributes, in place), in one compiled
    pass over the samples: a block of a 128-vehicle sweep is 10^5 samples, which whole-array numpy
    took through some fifty temporaries.  The block's own sums are formed first and then added, in
    sample order, as numpy's reductions over the block did."""
    position, position_ref, attitude, attitude_ref, inputs = samples
    count, late_count = counts
    sq, late_sq, late_att_sq, late_axis_sq, late_max, min_cos_tilt, variation, last_u, last_rel, tube_rel = sums
    outside_seen, outside_last = flags
    steps, n = valid.shape
    shared_ref = position_ref.shape[1] == 1
    block_sq, block_late_sq, block_att_sq = np.zeros(n), np.zeros(n), np.zeros(n)
    block_axis_sq, block_variation = np.zeros((n, 3)), np.zeros((n, 4))
    n_valid, n_late = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    last_outside = np.full(n, -1)
    for k in range(steps):
        late = rel[k] >= SETTLE_S
        for i in range(n):
            if not valid[k, i]:
                continue
            r = 0 if shared_ref else i
            ex, ey, ez = (position[k, i, 0] - position_ref[k, r, 0], position[k, i, 1] - position_ref[k, r, 1],
                          position[k, i, 2] - position_ref[k, r, 2])
            norm = math.sqrt(ex * ex + ey * ey + ez * ez)
            e2 = norm * norm
            block_sq[i] += e2
            if late:
                block_late_sq[i] += e2
                block_axis_sq[i, 0] += ex * ex
                block_axis_sq[i, 1] += ey * ey
                block_axis_sq[i, 2] += ez * ez
                late_max[i] = _nan_max(late_max[i], norm)
                ax = attitude[k, i, 0] - attitude_ref[k, i, 0]
                ay = attitude[k, i, 1] - attitude_ref[k, i, 1]
                az = (attitude[k, i, 2] - attitude_ref[k, i, 2] + math.pi) % (2 * math.pi) - math.pi
                block_att_sq[i] += ax * ax + ay * ay + az * az
                n_late[i] += 1
            if norm > TUBE_RADIUS_M:
                last_outside[i] = k
            if k > 0 and valid[k - 1, i]:
                for j in range(4):
                    block_variation[i, j] += abs(inputs[k, i, j] - inputs[k - 1, i, j])
            c = min(max(math.cos(attitude[k, i, 0]) * math.cos(attitude[k, i, 1]), -1.0), 1.0)
            min_cos_tilt[i] = -_nan_max(-min_cos_tilt[i], -c)
            n_valid[i] += 1
    for i in range(n):
        sq[i] += block_sq[i]
        late_sq[i] += block_late_sq[i]
        late_att_sq[i] += block_att_sq[i]
        for j in range(3):
            late_axis_sq[i, j] += block_axis_sq[i, j]
        for j in range(4):
            variation[i, j] += block_variation[i, j]
        if valid[0, i] and count[i] > 0:  # across the block boundary
            for j in range(4):
                variation[i, j] += abs(inputs[0, i, j] - last_u[i, j])
        # into the tube: the sample after the last one outside, if any follows
        outside = last_outside[i] >= 0
        follows = outside and last_outside[i] + 1 < n_valid[i]
        if follows:
            tube_rel[i] = rel[last_outside[i] + 1]
        inside_now = not outside and outside_last[i] and n_valid[i] > 0
        if inside_now:
            tube_rel[i] = rel[0]
        outside_last[i] = not follows if outside else outside_last[i] and not inside_now
        outside_seen[i] = outside_seen[i] or outside
        if n_valid[i] > 0:
            for j in range(4):
                last_u[i, j] = inputs[n_valid[i] - 1, i, j]
            last_rel[i] = rel[n_valid[i] - 1]
        count[i] += n_valid[i]
        late_count[i] += n_late[i]


def json_safe(value: Any) -> Any:
    """Replace non-finite floats by None, recursively (numpy values via ``tolist``), so any JSON
    writer produces standard JSON; used for metrics files and the zenoh samples alike."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    tolist = getattr(value, "tolist", None)
    return json_safe(tolist()) if tolist is not None else value
