"""The event tracker's compiled scans (vcrw_mj.engine.event_scans) against the numpy
formulations they replace, to the last bit, on random blocks of samples: contact
chatter, rises and falls at the first sample, irregular time steps, resets of the
clock, NaNs, runs open across blocks. The tracker's decisions are built on these
values, so equal values give equal events."""
from __future__ import annotations

import numpy as np
import pytest

from vcrw_mj.engine import event_scans as S

EPS = 1e-6
SEEDS = range(12)


def _times(rng, n, resets=False):
    t = np.cumsum(rng.choice([1e-5, 5e-4, 2e-3], n)) + rng.uniform(0.0, 1.0)
    if resets and n > 3:                # a clock that goes back or stands still
        i = rng.integers(1, n)
        t[i] = t[i - 1] - rng.choice([0.0, 1e-4])
    return t


def _forces(rng, n, nf=8):
    """Normal forces: feet loaded or not, with one-sample chatter and tiny values."""
    down = rng.random(nf) < 0.5
    f = np.where(down, rng.uniform(1.0, 50.0, (n, nf)), 0.0)
    flicker = rng.random((n, nf)) < 0.15
    f = np.where(flicker, np.where(f > 0, 0.0, rng.uniform(0.0, 3.0, (n, nf))), f)
    f[rng.random((n, nf)) < 0.05] = EPS          # at the threshold: not loaded
    return f


def _bits_equal(a, b) -> bool:
    return np.array_equal(np.asarray(a, float).view(np.int64), np.asarray(b, float).view(np.int64))


# -- the numpy formulations (the tracker's code before it was compiled) ----------------
def contacts_numpy(t, fn, was, last_rose, clear_after, eps):
    raw = fn > eps
    prev = np.concatenate((was[None], raw[:-1]))
    on, off = raw & ~prev, ~raw & prev
    rose = np.where(on.any(axis=1), t, -np.inf)
    lr = np.maximum.accumulate(np.concatenate(([last_rose], rose)))[1:]
    clear = t - lr >= clear_after
    changes = sorted([(int(i), 1, int(k)) for i, k in zip(*np.nonzero(on))]
                     + [(int(i), 0, int(k)) for i, k in zip(*np.nonzero(off))])
    return raw, changes, float(lr[-1]), clear


def held_from_numpy(t, cond, since, hold):
    if not cond.any():
        return None, None
    hit = None
    prev = np.concatenate(([since is not None], cond[:-1]))
    starts = np.flatnonzero(cond & ~prev)
    run_start = np.full(len(t), np.nan)
    if since is not None:
        run_start[0] = since
    run_start[starts] = t[starts]
    idx = np.where(~np.isnan(run_start), np.arange(len(t)), 0)
    np.maximum.accumulate(idx, out=idx)
    filled = run_start[idx]
    ok = cond & (t - filled >= hold)
    if ok.any():
        hit = int(np.argmax(ok))
    return hit, (float(filled[-1]) if cond[-1] else None)


def trouble_numpy(t, t_end, finite, rate, spring_length, rollback, stop_rate, hold,
                  since, collapse):
    reset = np.concatenate(([t[0] < t_end], np.diff(t) <= 0))
    nb = ~finite | reset
    numerical = int(np.argmax(nb)) if nb.any() else -1
    back, turned = -1, 0
    if (rate < -rollback).any():
        back = int(np.argmax(rate < -rollback))
        before = np.flatnonzero(rate[:back] >= 0)
        turned = int(before[-1]) if len(before) else 0
    hit, start = held_from_numpy(t, np.abs(rate) < stop_rate, since, hold)
    short = (spring_length < collapse).any(axis=1)
    collapsed = int(np.argmax(short)) if short.any() else -1
    return numerical, back, turned, -1 if hit is None else hit, start, collapsed


def liftoff_numpy(t, z, raw, k, since, i0, hold, rise):
    back = np.flatnonzero(raw[i0 + 1:, k])
    stop = len(t) if len(back) == 0 else i0 + 1 + int(back[0])
    seg = slice(i0, stop)
    ok = (t[seg] - since >= hold) | (z[seg, k] > rise)
    return i0 + int(np.argmax(ok)) if ok.any() else -1


def stretch_numpy(a, b, x, fn, fx, down_mask, x_down, slip, eps, fn_mean, clear, min_force):
    """(foot, sample) of the first slide, and the peaks (None where nothing is selected)."""
    seg = slice(a, b)
    down = np.flatnonzero(down_mask)
    slid = (np.abs(x[seg, down] - x_down[down]) > slip) & (fn[seg, down] > eps)
    if slid.any():
        j = int(np.argmax(slid.any(axis=0)))
        return int(down[j]), a + int(np.argmax(slid[:, j])), None, None
    c = clear[seg]
    peak = float(fn_mean[seg][c].max()) if c.any() else None
    checked = fn[seg] > min_force
    ratio = (float((np.abs(fx[seg][checked]) / fn[seg][checked]).max()) if checked.any()
             else None)
    return -1, -1, peak, ratio


# -- the comparisons -------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_contacts_equal_the_numpy_formulation(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.choice([1, 2, 40, 333]))
    t, fn = _times(rng, n), _forces(rng, n)
    was = rng.random(8) < 0.5
    last_rose = float(rng.choice([-np.inf, t[0] - 0.01]))
    window = float(rng.choice([0.0, 5e-3, 0.02]))
    want = contacts_numpy(t, fn, was, last_rose, window, EPS)
    raw, changes, lr, clear = S.contacts(t, fn, was, last_rose, window, EPS)
    np.testing.assert_array_equal(raw, want[0])
    assert [tuple(c) for c in changes.tolist()] == want[1]
    assert _bits_equal(lr, want[2])
    np.testing.assert_array_equal(clear, want[3])


def test_contacts_on_strided_views_of_a_block():
    """The tracker passes a view (force[..., 1]) of an (N, 8, 2) array."""
    rng = np.random.default_rng(99)
    force = np.stack([rng.normal(0, 5, (40, 8)), _forces(rng, 40)], axis=-1)
    t = _times(rng, 40)
    was = np.zeros(8, bool)
    got = S.contacts(t, force[..., 1], was, -np.inf, 5e-3, EPS)
    want = contacts_numpy(t, force[..., 1], was, -np.inf, 5e-3, EPS)
    np.testing.assert_array_equal(got[0], want[0])
    assert [tuple(c) for c in got[1].tolist()] == want[1]


@pytest.mark.parametrize("seed", SEEDS)
def test_trouble_equals_the_numpy_formulation(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.choice([1, 3, 40, 500]))
    t = _times(rng, n, resets=seed % 3 == 0)
    finite = rng.random(n) > (0.01 if seed % 2 else 0.0)
    # limb rates: walking, slowing to a stop, turning back
    rate = np.where(rng.random(n) < 0.5, rng.uniform(-0.3, 2.0, n), rng.uniform(-0.03, 0.03, n))
    rate[: n // 3] = np.abs(rate[: n // 3]) if seed % 4 else rate[: n // 3]
    rate[rng.random(n) < 0.01] = np.nan
    spring = np.where(rng.random((n, 8)) < 0.002, 5e-5, rng.uniform(0.15, 0.2, (n, 8)))
    t_end = float(t[0] - (1e-3 if seed % 5 else -1e-3))
    since = None if seed % 2 else float(t[0] - rng.uniform(0.0, 0.6))
    hold = float(rng.choice([0.0, 1e-3, 0.5]))
    want = trouble_numpy(t, t_end, finite, rate, spring, 0.1, 0.02, hold, since, 1e-4)
    got = S.trouble(t, t_end, finite, rate, spring, 0.1, 0.02, hold,
                    np.nan if since is None else since, 1e-4)
    assert got[:4] == want[:4] and got[5] == want[5]
    assert (np.isnan(got[4]) if want[4] is None else _bits_equal(got[4], want[4]))


@pytest.mark.parametrize("seed", SEEDS)
def test_liftoff_confirmation_equals_the_numpy_formulation(seed):
    rng = np.random.default_rng(seed)
    n = 60
    t = _times(rng, n)
    fn = _forces(rng, n)
    raw = fn > EPS
    z = np.where(rng.random((n, 8)) < 0.1, rng.uniform(0, 1e-3, (n, 8)), 0.0)
    for k in range(8):
        for i0 in (0, int(rng.integers(0, n)), n - 1):
            since = float(t[i0] - rng.uniform(0.0, 0.04))
            for hold, rise in ((30e-3, 0.5e-3), (0.0, 0.5e-3), (1.0, 1e-6)):
                assert (S.liftoff_at(t, z, raw, k, since, i0, hold, rise)
                        == liftoff_numpy(t, z, raw, k, since, i0, hold, rise))


@pytest.mark.parametrize("seed", SEEDS)
def test_stretch_equals_the_numpy_formulation(seed):
    rng = np.random.default_rng(seed)
    n = 80
    fn = _forces(rng, n)
    fx = rng.normal(0.0, 10.0, (n, 8))
    x_down = rng.normal(0.0, 1.0, 8)
    x = x_down + np.where(rng.random((n, 8)) < 0.02, 0.01, 1e-4) * rng.normal(0, 1, (n, 8))
    fn_mean = rng.uniform(0.0, 60.0, (n, 8))
    if seed % 3 == 0:                                  # NaNs: numpy's max is NaN
        fn_mean[rng.integers(0, n), rng.integers(0, 8)] = np.nan
        fx[rng.integers(0, n), rng.integers(0, 8)] = np.nan
    clear = rng.random(n) < (0.5 if seed % 2 else 0.02)
    down = rng.random(8) < 0.4
    min_force = float(rng.choice([0.5, 30.0, 1e9]))
    for a, b in ((0, n), (0, 1), (int(rng.integers(0, n)), n), (5, 5 + int(rng.integers(1, 20)))):
        want = stretch_numpy(a, b, x, fn, fx, down, x_down, 5e-3, EPS, fn_mean, clear,
                             min_force)
        got = S.stretch(a, b, x, fn, fx, down, x_down, 5e-3, EPS, True, fn_mean, clear,
                        min_force)
        assert got[:2] == want[:2]
        if want[0] >= 0:
            continue
        for g, w in zip(got[2:], want[2:]):     # numpy's max of nothing: -inf here
            assert _bits_equal(g, -np.inf if w is None else w) or (np.isnan(g) and np.isnan(w))


@pytest.mark.parametrize("n, n0, window", [(12, 0, 5e-3), (51, 11, 5e-3), (400, 150, 0.1),
                                            (700, 0, 0.5)])
def test_window_means_equal_the_numpy_formulation(n, n0, window):
    """The averaged normal forces are those of the numpy expression they replace, to
    the last bit: trapezoids summed as np.add.reduceat sums them, over irregular
    steps, windows of 1 to 600 rows (numpy sums more than 128 in halves)."""
    rng = np.random.default_rng(n)
    tt = np.cumsum(rng.choice([1e-5, 5e-4, 2e-3], n))
    ff = rng.uniform(0.0, 50.0, (n, 8)) * (rng.random((n, 8)) < 0.8)
    seg = np.vstack([0.5 * (ff[1:] + ff[:-1]) * np.diff(tt)[:, None], np.zeros((1, 8))])
    idx = np.arange(n0, n)
    start = np.searchsorted(tt, tt[idx] - window, side="left")
    empty = start >= idx
    bounds = np.column_stack([np.where(empty, idx, start), idx]).ravel()
    area = np.add.reduceat(seg, np.minimum(bounds, n - 1), axis=0)[::2]
    span = tt[idx] - tt[np.minimum(start, idx)]
    expected = np.where(empty[:, None], ff[idx], area / np.where(empty, 1.0, span)[:, None])
    mean, last = S.window_means(tt, ff, n0, window)
    np.testing.assert_array_equal(mean, expected)
    assert last == start[-1]


def test_averaged_blocks_carry_their_tail_as_the_concatenation_did():
    """Block after block, each block's means and the tail it leaves equal the numpy
    formulation's: the tail concatenated before the block, cut before the last row's
    window (blocks of 1 to 50 samples, windows that reach back over several)."""
    rng = np.random.default_rng(7)
    t_all = _times(rng, 400)
    f_all = _forces(rng, 400)
    tail = (np.zeros(0), np.zeros((0, 8)))
    ref_tail = None
    lo = 0
    while lo < len(t_all):
        hi = min(len(t_all), lo + int(rng.integers(1, 50)))
        t, fn = t_all[lo:hi], f_all[lo:hi]
        if ref_tail is None:
            tt, ff = np.ascontiguousarray(t), np.ascontiguousarray(fn)
        else:
            tt, ff = np.concatenate((ref_tail[0], t)), np.concatenate((ref_tail[1], fn))
        want, start = S.window_means(tt, ff, len(tt) - len(t), 5e-3)
        keep = max(int(start) - 1, 0)
        ref_tail = (tt[keep:], ff[keep:])
        mean, *tail = S.averaged(*tail, t, fn, 5e-3)
        assert _bits_equal(mean, want)
        assert _bits_equal(tail[0], ref_tail[0]) and _bits_equal(tail[1], ref_tail[1])
        lo = hi
