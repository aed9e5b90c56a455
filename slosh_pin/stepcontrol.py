"""Error-controlled step sizes on a ladder h = h_sample 2^j, so that steps land on the sample grid (a
step of several sample intervals records the samples inside it from its scheme's dense output).

A step's embedded error estimate is measured against ``rtol`` times the size of the state's deviation
from steady spin (the nutation and slosh motion whose growth rate is fitted: a relative error per unit
time of that deviation is a spurious growth rate), plus a floor far below any physical deviation.
After an accepted step the level climbs one rung when floor(log2(SAFETY * ratio^(-1/order))) >= 1,
else stays; a step whose ratio exceeds 1 is rejected and retried that many rungs lower (one to four). Sizes are powers of two of the sample
interval, so a cached per-size factorisation (the exponential scheme's phi-functions) is reused and
every sample time is hit exactly.
"""
from __future__ import annotations

import math

import numpy as np

SAFETY = 0.8
#: lowest rung: h_sample / 2^LOWEST (far below any stable step of the bundled or generated stacks)
LOWEST = 30
#: a step's error below this fraction of the state's size (|v|, rad/s) always counts as met (round-off)
FLOOR = 1e-14


def weighted_norm(x: np.ndarray, nv: int, w: float) -> float:
    """2-norm of a state-like vector whose first nv entries are rates and the rest angles/tangents:
    the tangents weighted by w rad/s so that both are in rad/s."""
    return math.sqrt(float(x[:nv].dot(x[:nv])) + w * w * float(x[nv:].dot(x[nv:])))


class Tolerance:
    """error / tolerance of a step: weighted_norm(err) / (rtol * deviation + atol * v_scale + FLOOR * v_scale)."""

    def __init__(self, rtol: float, nv: int, w: float, v_scale: float, atol: float = 0.0):
        self.rtol, self.nv, self.w = float(rtol), nv, float(w)
        self.floor = (FLOOR + float(atol)) * max(float(v_scale), 1e-300)
        self._weights: dict[int, np.ndarray] = {}  # state length -> of_deviations' weights

    def size(self, z: np.ndarray) -> float:
        return weighted_norm(z, self.nv, self.w)

    def ratio(self, err: np.ndarray, deviation: float) -> float:
        return self.size(err) / (self.rtol * deviation + self.floor)

    def of_deviations(self, rows: np.ndarray) -> float:
        """The ratio of err against the larger deviation of a step's two ends (the exponential scheme's
        norm), from rows = (z0, err, z1) stacked (3, n): the three squared sizes as one product with the
        weights (1 for the nv rates, w^2 for the tangents; the step's hot path, where three sizes cost
        ~25 us of numpy calls). Equal to :meth:`ratio` of :meth:`size` to rounding."""
        weights = self._weights.get(rows.shape[1])
        if weights is None:
            weights = self._weights[rows.shape[1]] = np.r_[np.ones(self.nv), np.full(rows.shape[1] - self.nv,
                                                                                         self.w * self.w)]
        a, e, b = (rows * rows).dot(weights).tolist()
        return math.sqrt(e) / (self.rtol * math.sqrt(max(a, b)) + self.floor)


class StepLadder:
    """The step-size ladder of one run: rungs j <= ``highest`` with h_j = sample * 2^j; time is counted
    in ticks of the lowest rung, so the clock is exact."""

    def __init__(self, sample: float, duration: float, order: int, highest: int = 0):
        self.sample, self.order, self.highest = float(sample), int(order), int(highest)
        self.tick = self.sample / 2.0 ** LOWEST
        self.ticks_per_sample = 2 ** LOWEST
        self.end = int(math.ceil(float(duration) / self.sample - 1e-9)) * self.ticks_per_sample
        self.n = 0          # ticks done
        self.level = 0
        self.rejected = 0
        self.accepted = 0

    @property
    def t(self) -> float:
        return self.n * self.tick

    @property
    def done(self) -> bool:
        return self.n >= self.end

    def start(self, h: float) -> None:
        """Start on the highest rung not above h (s)."""
        self.level = min(self.highest, max(-LOWEST, int(math.floor(math.log2(h / self.sample)))))

    def proposal(self) -> int:
        """The rung of the next step: the controller's, lowered until it is aligned with the clock and
        does not pass the end."""
        j = self.level
        while j > -LOWEST:
            span = 2 ** (j + LOWEST)
            if self.n % span == 0 and self.n + span <= self.end:
                break
            j -= 1
        return j

    def h(self, j: int) -> float:
        return self.sample * 2.0 ** j

    def judge(self, j: int, ratio: float) -> bool:
        """Record the error ratio of a step taken at rung j; True when it is accepted (the clock moves)."""
        ratio = ratio if math.isfinite(ratio) else math.inf
        factor = SAFETY * (ratio ** (-1.0 / self.order) if ratio > 0 else 2.0)
        up = min(1, max(-4, int(math.floor(math.log2(factor))))) if factor > 0 else -4
        if ratio <= 1.0:
            # an accepted step keeps its rung (or climbs one): the error estimate swings with the phase
            # of the nutation (5-30x between steps, measured), so stepping down on a near miss and
            # waiting for a small ratio to climb back cost 2-3x the steps
            self.n += 2 ** (j + LOWEST)
            self.accepted += 1
            self.level = min(self.highest, max(self.level, j) + max(up, 0))
            return True
        self.rejected += 1
        self.level = max(-LOWEST, j + min(up, -1))
        return False

    @property
    def at_sample(self) -> bool:
        return self.n % self.ticks_per_sample == 0

    def inside(self, h: float) -> tuple[tuple[float, float], ...]:
        """(offset from the step's start, time) in s of the samples strictly inside the step of h s
        just accepted: offsets k h_sample for k = 1 .. 2^j - 1 on rung j > 0 (its start is on the
        sample grid), none on lower rungs; times on the clock's own tick count, as at a step's end."""
        k = int(round(h / self.sample))
        n0 = self.n - k * self.ticks_per_sample
        return tuple((self.sample * i, (n0 + i * self.ticks_per_sample) * self.tick) for i in range(1, k))


class FixedSteps:
    """The same clock for a fixed step h: ``n_steps`` steps, a sample every ``every`` steps."""

    order = 0

    def __init__(self, h: float, n_steps: int, every: int):
        self.step_h, self.end, self.every = float(h), int(n_steps), int(every)
        self.n = 0
        self.accepted = self.rejected = 0

    @property
    def t(self) -> float:
        return self.n * self.step_h

    @property
    def done(self) -> bool:
        return self.n >= self.end

    def proposal(self) -> int:
        return 0

    def h(self, j: int) -> float:
        return self.step_h

    def judge(self, j: int, ratio: float) -> bool:
        self.n += 1
        self.accepted += 1
        return True

    @property
    def at_sample(self) -> bool:
        return self.n % self.every == 0 or self.n == self.end

    def inside(self, h: float) -> tuple:
        return ()  # a fixed step never spans a sample
