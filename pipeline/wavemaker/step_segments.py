"""Step segments of rig-controller protocol v2: a cubic step-time law per segment, in fixed point.

A *ramp* segment is ``steps`` micro-steps in one direction whose intervals change by a constant
second difference ("jerk"), so a segment follows a stretch of the plan where the step rate rises or
falls smoothly: one wave period is a few tens of segments instead of thousands.  The board plays it
with integer additions only (``firmware/PROTOCOL.md``, "Segments and timing"); :func:`expand` is that
arithmetic in Python, bit for bit, and :func:`fit` builds segments from a plan's step times so that
every step the board makes is within :data:`TOLERANCE_US` of the plan's.

Fixed point (all board arithmetic is in units of 2^-44 µs, ``FRAC_BITS``)::

    v0 = interval · 2^28        interval  u32, unit 2^-16 µs      (first step's interval)
    d0 = delta · 2^(e+12)       delta     i24, unit 2^(e-32) µs/step
    j  = jerk · 2^(2e)          jerk      i24, unit 2^(2e-44) µs/step²    (scale e = 0..24)
    v_m = v0 + (m-1)·d0 + C(m-1, 2)·j                 interval before step m (m = 1..steps)
    t_k = S + floor((2^43 + v_1 + … + v_k) / 2^44)    board time of step k (µs)

``S`` is the board time the segment starts at: the previous segment's last step (or the end of a
dwell, or START).  A *plain* segment is protocol v1's: ``steps`` steps exactly ``interval`` whole µs
apart (``steps = 0``: a dwell of ``interval`` µs).  A segment is a :class:`Segment` tuple
``(steps, direction 1|0, interval, delta, jerk, scale)``, ``scale = PLAIN`` (−1) for a plain one.
"""

from __future__ import annotations

import hashlib
import math
from typing import NamedTuple

import numpy as np

FRAC_BITS = 44  # board time arithmetic: 2^-44 µs
INTERVAL_SHIFT = 28  # interval field (2^-16 µs) -> 2^-44 µs
MAX_SCALE = 24
MANTISSA_MAX = (1 << 23) - 1  # delta and jerk are signed 24-bit fields
MAX_STEPS = 65535
PLAIN = -1
END_TOL_US = 1
TOLERANCE_US = 2  # |board step time − plan step time| ≤ 2 µs for every step fit() emits
_HALF = 1 << (FRAC_BITS - 1)
_MASK = (1 << FRAC_BITS) - 1
_V_LIMIT = 1 << 60  # every interval of a ramp segment is below 2^60 units (65 536 µs)
RAMP_MAX_INTERVAL_US = (1 << 32) >> 16  # 65 536 µs: slower steps go in plain segments


class Segment(NamedTuple):
    """One APPEND segment; ``Segment(steps, direction, interval_us)`` is a plain (v1) segment."""

    steps: int
    direction: int  # 1 = positive (position increases), 0 = negative
    interval: int  # plain: whole µs; ramp: 2^-16 µs
    delta: int = 0  # ramp: i24, 2^(scale-32) µs per step
    jerk: int = 0  # ramp: i24, 2^(2 scale-44) µs per step²
    scale: int = PLAIN  # 0..24 for a ramp segment, PLAIN for a plain one


def _bitlen(x: int) -> int:
    return abs(int(x)).bit_length()


def ramp_values(seg: Segment) -> tuple[int, int, int]:
    """(v0, d0, j) of a ramp segment in 2^-44 µs units (first interval, first difference, jerk)."""
    return seg.interval << INTERVAL_SHIFT, seg.delta << (seg.scale + 12), seg.jerk << (2 * seg.scale)


def validate(seg: Segment) -> str | None:
    """Why the board refuses ``seg`` with BAD_VALUE (None if it does not), the board's rule exactly.

    A ramp segment must have 1..65535 steps, scale 0..24, a monotone interval sequence (the first
    and last first differences do not have opposite signs) and every interval in [0, 2^60) units;
    the products the board forms must stay below 2^62 (checked by bit length, as the board does)."""
    n, d = int(seg.steps), int(seg.direction)
    if not 0 <= n <= MAX_STEPS or d not in (0, 1):
        return f"steps {n} must be 0..{MAX_STEPS} and direction {d} 0 or 1"
    if not 0 <= seg.interval < 1 << 32:
        return f"interval {seg.interval} does not fit u32"
    if not (-MANTISSA_MAX - 1 <= seg.delta <= MANTISSA_MAX and -MANTISSA_MAX - 1 <= seg.jerk <= MANTISSA_MAX):
        return f"delta {seg.delta} or jerk {seg.jerk} does not fit i24"
    if seg.scale == PLAIN:
        if seg.delta or seg.jerk:
            return "a plain segment has delta = jerk = 0"
        if seg.interval == 0:
            return "interval 0 µs"
        return None
    if not 0 <= seg.scale <= MAX_SCALE:
        return f"scale {seg.scale} must be 0..{MAX_SCALE} (or plain)"
    if n == 0:
        return "a dwell is a plain segment"
    if n == 1:
        return None
    why, change = _ramp_check(seg)
    if why is None and not 0 <= (seg.interval << INTERVAL_SHIFT) + change < _V_LIMIT:
        why = f"last interval {((seg.interval << INTERVAL_SHIFT) + change) / 2**FRAC_BITS:.3f} µs out of range"
    return why


def _ramp_check(seg: Segment) -> tuple[str | None, int]:
    """(reason or None, v_n − v_1 in 2^-44 µs) of a ramp segment with at least 2 steps, ignoring
    the range of v_1 itself (``validate`` adds it)."""
    n = int(seg.steps)
    _, d0, j = ramp_values(seg)
    if n >= 3 and _bitlen(seg.jerk) + 2 * seg.scale + (n - 2).bit_length() > 62:
        return "jerk too large for this many steps", 0
    last = d0 + (n - 2) * j
    if (d0 < 0 < last) or (last < 0 < d0):
        return "intervals not monotone within the segment", 0
    if abs(last) >= _V_LIMIT:
        return "last interval difference out of range", 0
    s2 = abs(d0) + abs(last)
    if s2.bit_length() + (n - 1).bit_length() > 62:
        return "interval change too large for this many steps", 0
    change = (n - 1) * s2 // 2
    return None, (-change if (d0 < 0 or last < 0) else change)


def min_interval_us(seg: Segment) -> int:
    """Whole µs of the segment's shortest nominal interval: what the board checks against the
    maximum step rate (``min_interval_us · max_step_rate_hz ≥ 10⁶``); every step the board makes is
    at least this long after the previous one.  Call only on a segment :func:`validate` accepts."""
    if seg.scale == PLAIN:
        return int(seg.interval)
    v0 = seg.interval << INTERVAL_SHIFT
    vn = v0 if seg.steps <= 1 else v0 + _ramp_check(seg)[1]
    return min(v0, vn) >> FRAC_BITS


def expand(segments: list[Segment] | list[tuple[int, ...]], start_us: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Every step the board makes for ``segments`` started at board time ``start_us``: times (µs,
    int64) and directions (+1/−1, int8), by the board's own integer arithmetic."""
    times: list[np.ndarray] = []
    dirs: list[np.ndarray] = []
    s = int(start_us)
    for raw in segments:
        seg = Segment(*raw)
        t = segment_times(seg, s)
        if t.size:
            times.append(t)
            dirs.append(np.full(t.size, 1 if seg.direction else -1, np.int8))
            s = int(t[-1])
        else:  # dwell
            s += int(seg.interval)
    if not times:
        return np.zeros(0, np.int64), np.zeros(0, np.int8)
    return np.concatenate(times), np.concatenate(dirs)


def segment_times(seg: Segment, start_us: int) -> np.ndarray:
    """Board times (µs, int64) of the steps of one valid segment that starts at ``start_us``."""
    n = int(seg.steps)
    if seg.scale == PLAIN:
        return start_us + int(seg.interval) * np.arange(1, n + 1, dtype=np.int64)
    v0, d0, j = ramp_values(seg)
    m = np.arange(n, dtype=np.int64)  # m - 1 for steps m = 1..n
    v = v0 + m * d0 + (m * (m - 1) // 2) * j  # every term stays below 2^62 for a valid segment
    hi = np.cumsum(v >> FRAC_BITS)  # split so that the sums stay inside int64
    lo = np.cumsum(v & _MASK)
    return start_us + hi + ((_HALF + lo) >> FRAC_BITS)


# --- building segments from a plan ------------------------------------------------------------------

_K = np.arange(1, MAX_STEPS + 1, dtype=float)
_BASIS = np.stack([_K, _K * (_K - 1) / 2, _K * (_K - 1) * (_K - 2) / 6], axis=1)  # k, C(k,2), C(k,3)


_SIGNS = [(-1.0) ** np.arange(p + 1) for p in range(4)]
_REF = {p: np.array([0.5 * (1 - math.cos(math.pi * i / p)) for i in range(p + 1)]) for p in (1, 2, 3)}


def _minimax(y: np.ndarray, order: int, budget: float) -> tuple[np.ndarray | None, float]:
    """Coefficients (v0, d0, j in µs) of f(k) = k v0 + C(k,2) d0 + C(k,3) j with max |f − y| ≤ budget
    over k = 1..L (Remez exchange with early exits), or None when the discrete minimax error exceeds
    it; and an estimate of that error (the fit's maximum error, or a lower bound of the minimax one)."""
    n = y.size
    if n <= order:  # interpolate exactly with the first n terms
        c = np.zeros(order)
        c[:n] = np.linalg.solve(_BASIS[:n, :n], y)
        return c, 0.0
    a = _BASIS[:n, :order]
    ref = np.rint((n - 1) * _REF[order]).astype(np.intp)
    if np.any(np.diff(ref) <= 0):
        ref = np.arange(order + 1) * (n - 1) // order
    signs = _SIGNS[order]
    m = np.empty((order + 1, order + 1))
    m[:, order] = signs
    for _ in range(40):
        m[:, :order] = a[ref]
        try:
            sol = np.linalg.solve(m, y[ref])
        except np.linalg.LinAlgError:
            return None, math.inf
        c, h = sol[:order], abs(float(sol[order]))
        if h > budget:
            return None, h  # a lower bound of the minimax error (de la Vallée Poussin)
        e = y - a @ c
        i = int(np.argmax(np.abs(e)))
        if abs(e[i]) <= budget:
            return c, float(abs(e[i]))
        if abs(e[i]) <= h * (1 + 1e-9):
            return None, h
        s = np.sign(e[i])
        pos = int(np.searchsorted(ref, i))
        ref = ref.copy()
        if pos == 0:
            if np.sign(e[ref[0]]) == s:
                ref[0] = i
            else:
                ref = np.concatenate([[i], ref[:-1]])
        elif pos == ref.size:
            if np.sign(e[ref[-1]]) == s:
                ref[-1] = i
            else:
                ref = np.concatenate([ref[1:], [i]])
        elif np.sign(e[ref[pos - 1]]) == s:
            ref[pos - 1] = i
        else:
            ref[pos] = i
    return None, math.inf


def _scale_for(d0: float, j: float) -> int | None:
    """Smallest scale whose delta and jerk mantissas hold d0 and j (µs/step, µs/step²)."""
    e = 0
    if d0:
        e = max(e, math.floor(math.log2(abs(d0))) + 10)  # |d0|·2^(32-e) < 2^22
    if j:
        e = max(e, (math.floor(math.log2(abs(j))) + 23) // 2 + 1)  # |j|·2^(44-2e) < 2^22
    return e if e <= MAX_SCALE else None


_NO_FIT = Segment(0, 0, 0)  # _ramp's answer when no polynomial of that order is close enough
_BUDGET_MARGIN_US = 0.02


def _ramp(y: np.ndarray, min_us: int, order: int, tol_us: int, err: list[float]) -> Segment | None:
    """A ramp segment whose board times are within tol_us of y (µs after the start) and whose
    intervals never go below min_us; None if this order's best fit breaks another rule, _NO_FIT if
    even the best fit is too far (then no lower order fits either).  y holds at least 2 steps.
    Appends the order's minimax error estimate (µs) to ``err``."""
    n = y.size
    k = _K[:n]
    yf = y.astype(float)
    budget = tol_us + 0.5 - _BUDGET_MARGIN_US
    if order > 1:
        c, e_fit = _minimax(yf, order, budget)
        err.append(e_fit)
        if c is None:
            return _NO_FIT
        d0, j = float(c[1]), (float(c[2]) if order > 2 else 0.0)
        e = _scale_for(d0, j)
        if e is None:
            return None
        delta = round(d0 * 2.0 ** (32 - e))
        jerk = round(j * 2.0 ** (44 - 2 * e))
        if max(abs(delta), abs(jerk)) > MANTISSA_MAX:
            return None
    else:
        e, delta, jerk = 0, 0, 0
    # With delta and jerk fixed, v0 is free in an interval: every |f(k) - y_k| <= tol + 0.5 and the
    # rate bound min(v_1, v_n) >= min_us.  Pick it exactly, then verify with the board's arithmetic.
    dq, jq = delta * 2.0 ** (e - 32), jerk * 2.0 ** (2 * e - 44)
    rest = y - (k * (k - 1) / 2 * dq + k * (k - 1) * (k - 2) / 6 * jq)
    wide = np.full(n, tol_us + 0.5 - 1e-6)
    wide[-1] = END_TOL_US + 0.5 - 1e-6  # end close to the plan: the next segment starts clean
    lo, hi = float(np.max((rest - wide) / k)), float(np.min((rest + wide) / k))
    why, change_units = _ramp_check(Segment(n, 1, 0, delta, jerk, e))
    if why is not None:
        return None
    change = change_units / 2.0**FRAC_BITS  # v_n - v_1, µs
    lo = max(lo, min_us, min_us - change)
    if lo > hi:
        return None
    target = 0.5 * (lo + hi)
    for interval in (round(target * 65536), math.ceil(lo * 65536), math.floor(hi * 65536)):
        seg = Segment(n, 1, interval, delta, jerk, e)
        if (
            lo * 65536 <= interval <= hi * 65536
            and 0 < interval < 1 << 32
            and validate(seg) is None
            and min_interval_us(seg) >= min_us
        ):
            return seg  # within the band in floating point; _longest checks the chosen one exactly
    return None


def _exact_ok(seg: Segment, y: np.ndarray, tol_us: int) -> bool:
    err = np.abs(segment_times(seg, 0) - y[: seg.steps])
    return bool(err.max() <= tol_us and err[-1] <= END_TOL_US)


def _longest(y_all: np.ndarray, m: int, limit: int, tol_us: int, guess: int) -> Segment:
    """The longest segment (to within 3 %) from the start of y_all (step times after the segment
    start, µs) whose intervals are all at least m µs.  The search starts at ``guess`` steps and
    steers by the fit error, which grows about as the 4th power of the length for a cubic."""
    budget = tol_us + 0.5 - _BUDGET_MARGIN_US

    def attempt(n: int) -> tuple[Segment | None, float]:
        y = y_all[:n]
        if n == 1:
            v = max(int(y[0]), m)
            return (Segment(1, 1, v) if abs(v - int(y[0])) <= tol_us else None), 0.0
        err: list[float] = []
        for order in (3, 2, 1):
            seg = _ramp(y, m, order, tol_us, err)
            if seg is _NO_FIT:
                return None, err[0]
            if seg is not None:
                return seg, err[0] if err else 0.0
        return None, math.nan  # failed on another rule than the error: no estimate

    best, _ = attempt(1)
    assert best is not None, "a single step always fits"
    good, bad = 1, limit + 1
    n = min(max(guess, 2), limit)
    for _ in range(60):
        seg, e = attempt(n)
        if seg is not None:
            best, good = seg, n
        else:
            bad = n
        if good == limit or bad - good <= max(1, good // 16):
            break
        pred = n * (0.97 * budget / e) ** 0.25 if math.isfinite(e) and e > 0 else math.nan
        if bad > limit:  # not bracketed yet: grow by at least a quarter, at most 4x
            want = 2.0 * n if math.isnan(pred) else min(max(pred, 1.25 * n), 4.0 * n)
        elif good == 1 and seg is None and n > 2:  # shrink by at least a fifth
            want = 0.5 * n if math.isnan(pred) else max(min(pred, 0.8 * n), 0.25 * n)
        else:  # bracketed: steer inside the middle half
            w = bad - good
            want = 0.5 * (good + bad) if math.isnan(pred) else min(max(pred, good + w / 4), bad - w / 4)
        n = min(max(round(want), good + 1), bad - 1, limit)
    while not _exact_ok(best, y_all, tol_us):  # rounding at the band's edge: take a shorter one
        shorter: Segment | None = None
        n = best.steps - 1
        while shorter is None:
            shorter, _ = attempt(n)
            n -= 1
        best = shorter
    return best


def fit(
    t_us: np.ndarray, dirs: np.ndarray, tol_us: int = TOLERANCE_US, min_interval: int | None = None
) -> list[Segment]:
    """Segments that play steps at ``t_us`` (µs from START, int, increasing) in directions ``dirs``
    (+1/−1): greedy (each segment as long as it can be), every step within ``tol_us`` of its time,
    every step count and direction as planned (so the same positions, the same travel limits), and
    no nominal interval below ``min_interval`` µs (default: the plan's shortest interval), so the
    board's rate check (:func:`min_interval_us`) passes whenever the plan's own intervals do."""
    t = np.asarray(t_us, dtype=np.int64)
    dv = np.asarray(dirs)
    n = t.size
    if n == 0:
        return []
    plan_iv = np.diff(np.concatenate([[0], t]))
    m = int(plan_iv.min()) if min_interval is None else int(min_interval)
    # breaks: a direction change, and around any step slower than a ramp segment can carry
    brk = np.zeros(n + 1, bool)
    brk[0] = brk[n] = True
    brk[1:n] |= dv[1:] != dv[:-1]
    slow = plan_iv >= RAMP_MAX_INTERVAL_US - 2 * tol_us - 1
    brk[:n] |= slow
    brk[1 : n + 1] |= slow
    stops = np.flatnonzero(brk)
    out: list[Segment] = []
    s, i, guess = 0, 0, 4
    # A stretch met again (every cycle of a regular wave with a whole-µs period) fits the same way:
    # the greedy search is deterministic, so a digest of its inputs finds the earlier answer.
    seen: dict[tuple[int, int, int, bytes], Segment] = {}
    for run_end in stops[1:]:
        while i < run_end:
            d = 1 if dv[i] > 0 else 0
            if slow[i]:  # plain, whole µs, exactly on time
                seg = Segment(1, d, int(t[i]) - s)
            else:
                limit = min(int(run_end) - i, MAX_STEPS)
                y = t[i : i + limit] - s
                key = (limit, guess, d, hashlib.blake2b(y.tobytes(), digest_size=16).digest())
                seg = seen.get(key) or _longest(y, m, limit, tol_us, guess)._replace(direction=d)
                seen[key] = seg
                guess = seg.steps
            out.append(seg)
            s = int(segment_times(seg, s)[-1])
            i += seg.steps
    return out


def queue_seconds(segments: list[Segment], capacity: int) -> float:
    """Seconds of motion a full queue of ``capacity`` segments holds at the worst point of the plan:
    the shortest time spanned by any ``capacity`` consecutive segments (the whole plan's duration if
    it has no more segments than that)."""
    ends = []
    s = 0
    for seg in segments:
        s = int(segment_times(seg, s)[-1]) if seg.steps else s + int(seg.interval)
        ends.append(s)
    if not ends:
        return 0.0
    cum = np.concatenate([[0], np.asarray(ends, dtype=np.int64)])
    if len(segments) <= capacity:
        return float(cum[-1]) / 1e6
    return float((cum[capacity:] - cum[:-capacity]).min()) / 1e6
