"""The event tracker's array work on a block of samples, compiled (numba).

vcrw_mj.engine.events.Tracker decides what the samples mean; these functions only find
things in them: contact flags and their changes, the first sample of each kind of
trouble, a lift-off's confirmation, slides and peaks over a stretch of samples, the
window-averaged normal forces. Each is one pass in compiled code where the numpy
formulation took tens of calls: the Gymnasium environment feeds the tracker a block
of 40 samples per step, on which the calls, not the arithmetic, were the cost. Every
number is computed as the numpy formulation computed it (the same operations on the
same operands, the same order of sums), so the tracker's events are the same to the
last bit (tests/test_event_scans.py holds the numpy formulations and compares).

Thresholds come in as arguments: this module sits below events.py, which owns them.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def contacts(t, fn, was, last_rose, clear_after, eps):
    """Contact flags of a block (N samples, nf feet) and their changes.

    ``fn`` (N, nf) normal forces, ``was`` (nf,) the flags before the block,
    ``last_rose`` the latest time a force rose from zero before it. Returns (raw,
    changes, last_rose, clear): raw = fn > eps; changes (M, 3) rows (sample, 0 for a
    fall to zero | 1 for a rise, foot), by sample, falls before rises, feet in order
    (the tracker's heap order); the latest rise; clear (N,) whether a sample is
    ``clear_after`` s or more past the latest rise."""
    n, nf = fn.shape
    raw = np.empty((n, nf), np.bool_)
    clear = np.empty(n, np.bool_)
    count = 0
    for i in range(n):
        rose = False
        for k in range(nf):
            r = fn[i, k] > eps
            raw[i, k] = r
            before = was[k] if i == 0 else raw[i - 1, k]
            if r != before:
                count += 1
                rose = rose or r
        # last_rose = np.maximum(last_rose, t[i]), which keeps a NaN of either
        if rose and last_rose == last_rose and (t[i] > last_rose or t[i] != t[i]):
            last_rose = t[i]
        clear[i] = t[i] - last_rose >= clear_after
    changes = np.empty((count, 3), np.int64)
    c = 0
    for i in range(n):
        for rise in (0, 1):
            for k in range(nf):
                before = was[k] if i == 0 else raw[i - 1, k]
                if raw[i, k] != before and raw[i, k] == (rise == 1):
                    changes[c, 0], changes[c, 1], changes[c, 2] = i, rise, k
                    c += 1
    return raw, changes, last_rose, clear


@njit(cache=True, nogil=True)
def trouble(t, t_end, finite, rate, spring_length, rollback_rate, stop_rate, stop_hold,
            stop_since, collapse_m):
    """First samples of trouble in a block (-1: none).

    Returns (numerical, back, turned, stopped, stop_since, collapsed): the first sample
    not finite or not after the one before it (the first compared with ``t_end``); the
    first whose mean limb rate ``rate`` is below -rollback_rate, and the last before it
    at or above zero (0 if none); the first at which |rate| < stop_rate has held for
    ``stop_hold`` s, counting from ``stop_since`` (NaN: no such run open) for a run open
    at the start, and the start of the run open at the end (NaN if none); the first
    with a spring shorter than collapse_m."""
    n = t.shape[0]
    numerical = -1
    for i in range(n):
        reset = t[0] < t_end if i == 0 else t[i] - t[i - 1] <= 0
        if not finite[i] or reset:
            numerical = i
            break
    back, turned = -1, 0
    for i in range(n):
        if rate[i] < -rollback_rate:
            back = i
            break
    for j in range(back - 1, -1, -1):
        if rate[j] >= 0:
            turned = j
            break
    stopped = -1
    run = stop_since
    for i in range(n):
        if abs(rate[i]) < stop_rate:
            if run != run:
                run = t[i]
            if stopped < 0 and t[i] - run >= stop_hold:
                stopped = i
        else:
            run = np.nan
    collapsed = -1
    for i in range(n):
        for k in range(spring_length.shape[1]):
            if spring_length[i, k] < collapse_m:
                collapsed = i
                break
        if collapsed >= 0:
            break
    return numerical, back, turned, stopped, run, collapsed


@njit(cache=True, nogil=True)
def liftoff_at(t, z, raw, k, since, i0, hold, rise):
    """First sample >= i0 at which foot k's zero run (since ``since``) has lasted ``hold``
    s or its tip height z has passed ``rise``, before its force comes back (-1: none)."""
    n = t.shape[0]
    stop = n
    for i in range(i0 + 1, n):
        if raw[i, k]:
            stop = i
            break
    for i in range(i0, stop):
        if t[i] - since >= hold or z[i, k] > rise:
            return i
    return -1


@njit(cache=True, nogil=True)
def _max_where(a, rows, lo, hi):
    """np.max of a[lo:hi][rows[lo:hi]] (all columns): NaN if one is NaN, -inf if none."""
    m = -np.inf
    for i in range(lo, hi):
        if rows[i]:
            for k in range(a.shape[1]):
                v = a[i, k]
                if v != v:
                    return np.nan
                if v > m:
                    m = v
    return m


@njit(cache=True, nogil=True)
def stretch(a, b, x, fn, fx, down, x_down, slip_m, eps, peaks, fn_mean, clear, min_force):
    """Over samples [a, b) with the feet ``down`` fixed: the first foot (in order) that
    slid more than slip_m from ``x_down`` while loaded (fn > eps), and its first such
    sample (-1, -1: none); with ``peaks``, the peak of fn_mean over the samples
    ``clear`` and the peak |fx| / fn where fn > min_force (each NaN if a value is NaN,
    -inf if there is none, as numpy's max of the selection, which the caller folds
    into its running peak with Python's max)."""
    for k in range(fn.shape[1]):
        if down[k]:
            for i in range(a, b):
                if abs(x[i, k] - x_down[k]) > slip_m and fn[i, k] > eps:
                    return k, i, -np.inf, -np.inf
    if not peaks:
        return -1, -1, -np.inf, -np.inf
    peak = _max_where(fn_mean, clear, a, b)
    ratio = -np.inf
    for i in range(a, b):
        for k in range(fn.shape[1]):
            if fn[i, k] > min_force:
                r = abs(fx[i, k]) / fn[i, k]
                if r != r:
                    ratio = np.nan
                elif r > ratio:
                    ratio = r
        if ratio != ratio:
            break
    return -1, -1, peak, ratio


@njit(cache=True, nogil=True, inline="always")
def _block_sum(a, lo, n, k):
    """_pairwise_sum for n <= 128: eight running sums, combined pairwise."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i, k]
        return res
    r0, r1, r2, r3 = a[lo, k], a[lo + 1, k], a[lo + 2, k], a[lo + 3, k]
    r4, r5, r6, r7 = a[lo + 4, k], a[lo + 5, k], a[lo + 6, k], a[lo + 7, k]
    i = 8
    while i < n - n % 8:
        r0 += a[lo + i, k]
        r1 += a[lo + i + 1, k]
        r2 += a[lo + i + 2, k]
        r3 += a[lo + i + 3, k]
        r4 += a[lo + i + 4, k]
        r5 += a[lo + i + 5, k]
        r6 += a[lo + i + 6, k]
        r7 += a[lo + i + 7, k]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i, k]
        i += 1
    return res


@njit(cache=True, nogil=True)
def _pairwise_sum(a, lo, n, k):
    """a[lo:lo + n, k].sum() in numpy's own order (pairwise, blocks of 8), so that the
    compiled sums equal numpy's to the last bit."""
    if n <= 128:
        return _block_sum(a, lo, n, k)
    half = n // 2
    half -= half % 8
    return _pairwise_sum(a, lo, half, k) + _pairwise_sum(a, lo + half, n - half, k)


@njit(cache=True, nogil=True)
def window_means(tt, ff, n0, window):
    """Rows n0.. of ff (N, nf) averaged over the ``window`` s before each (times tt):
    the trapezoids of the whole intervals inside it, summed as np.add.reduceat sums
    them, over their span; the sample itself where no interval fits. Also the first
    index of the last row's window."""
    n, nf = ff.shape
    seg = np.empty((n, nf))
    for r in range(n - 1):
        h = tt[r + 1] - tt[r]
        for k in range(nf):
            seg[r, k] = 0.5 * (ff[r + 1, k] + ff[r, k]) * h
    out = np.empty((n - n0, nf))
    s = 0
    for i in range(n0, n):
        s = np.searchsorted(tt, tt[i] - window)
        if s >= i:
            out[i - n0] = ff[i]
            continue
        span = tt[i] - tt[s]
        m = i - s - 1
        for k in range(nf):     # short windows: the sum's base case, inlined
            rest = (_block_sum(seg, s + 1, m, k) if m <= 128
                    else _pairwise_sum(seg, s + 1, m, k))
            out[i - n0, k] = (seg[s, k] + rest) / span
    return out, s


@njit(cache=True, nogil=True)
def averaged(tail_t, tail_f, t, fn, window):
    """window_means of a block's rows (t, fn) after the tail of the samples before it
    (tail_t, tail_f; empty for the first block): the means (N, nf), and the new tail,
    from the sample before the last row's window on (what the next block's windows
    can reach)."""
    nt, n = tail_t.shape[0], t.shape[0]
    tt = np.empty(nt + n)
    ff = np.empty((nt + n, fn.shape[1]))
    tt[:nt], tt[nt:] = tail_t, t
    ff[:nt], ff[nt:] = tail_f, fn
    mean, start = window_means(tt, ff, nt, window)
    keep = max(start - 1, 0)
    return mean, tt[keep:], ff[keep:]

