"""Uneven ground: the floor profile z = h(x) in the slope frame, the same for both engines.

The mean slope stays the parameter ``slope`` (gravity's tilt); the profile is the
floor's height above the mean plane along x (down the slope). Flat ground is h = 0
(``FLAT``). A profile comes from a spec (``parse_terrain``):

* ``rough:sigma=S,corr=C,seed=N``: a stationary Gaussian process with height standard
  deviation S [m] and covariance S^2 exp(-d^2 / (2 C^2)) at distance d, so its
  correlation length is C [m] and its rms slope S / C. It is the sum of Gaussian bumps
  of width C / sqrt(2) on a grid of spacing ``BUMP_SPACING`` C, with standard normal
  weights drawn per block of bumps from ``numpy.random.default_rng((STREAM, N, block))``:
  a given seed is the same ground whatever stretch of it is built, and S only scales
  it. It is infinitely smooth; its rms slope is limited to ``MAX_RMS_SLOPE`` so that it
  has no riser a tip could meet from the side. ``sigma=0`` is the flat slope.
* ``file:PROFILE.csv``: the points (x, z) [m] of a CSV file, with an optional header
  line ``x,z``; x strictly increasing. Between points, the C1 cubic through them with
  three-point slopes; no slope steeper than ``MAX_PROFILE_SLOPE``.

``Profile`` holds knots (x, h, h') and evaluates the cubic Hermite interpolant between
them: the rough profile's knots (spacing C / ``KNOTS_PER_CORR``) carry its exact values
and slopes. The exact solver evaluates it in compiled code (``height_slope``); the MuJoCo
engine samples it into a height field. Beyond its knots a profile is not defined: the
engines report a walk that leaves it, and ``Profile.covers`` tells before.
"""
from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .errors import InputError

#: Default correlation length of a rough profile when the spec gives none [m]. About
#: half a step (a step is 0.23 m for Table I): heights under successive footholds are
#: nearly independent (correlation exp(-0.23^2 / (2 corr^2)) = 0.07).
DEFAULT_CORR = 0.1
#: Default seed of a rough profile when the spec gives none.
DEFAULT_SEED = 0
#: A rough profile's rms slope sigma / corr may not exceed this: its steepest points
#: over a few hundred metres then stay below about MAX_PROFILE_SLOPE.
MAX_RMS_SLOPE = 0.1
#: No part of a profile may be steeper than this (tan(pi/8), half the angle between
#: neighbouring spokes): a steeper face is a riser a tip could meet from the side.
MAX_PROFILE_SLOPE = math.tan(math.pi / 8)
#: Bump grid spacing of a rough profile, in correlation lengths (bump width is
#: corr / sqrt(2); at this spacing its variance is stationary to 1e-16).
BUMP_SPACING = 0.5
#: Bumps summed on each side of a point, in bump widths (the rest weigh < 1e-14).
BUMP_REACH = 8.0
#: Knots per correlation length of a rough profile: the cubic Hermite interpolant
#: between exact knot values and slopes is then within 1e-6 sigma of the process
#: (slopes within 5e-5 of the rms slope).
KNOTS_PER_CORR = 16
#: Weights are drawn in blocks of this many bumps (one generator per block).
BUMP_BLOCK = 4096
#: Stream tag of the terrain generators (keeps them apart from any other seeded use).
STREAM = 0x7e77a1
#: Fewest points of a profile file.
MIN_FILE_POINTS = 4
#: A generated profile for a walk of a given duration reaches this speed times the
#: duration ahead of the start [m/s] (the walkers reach about 1.5 m/s at the steepest
#: slope they stand on) ...
WALK_SPEED_BOUND = 3.0
#: ... and a walk of a given number of steps this length per step, the most two spokes
#: can span, in limb half lengths L (a step is 0.77 L for Table I) ...
STEP_BOUND_L = 2.0
#: ... plus this margin behind the start and beyond the end [m].
WALK_MARGIN = 1.0


@njit(cache=True)
def height_slope(tx, tz, tdz, x):
    """(h, h') at x of the profile with knots tx, values tz, slopes tdz (no knots: flat,
    (0, 0)). Outside the knots: the tangent line at the nearest end."""
    n = tx.shape[0]
    if n == 0:
        return 0.0, 0.0
    if x <= tx[0]:
        return tz[0] + tdz[0] * (x - tx[0]), tdz[0]
    if x >= tx[n - 1]:
        return tz[n - 1] + tdz[n - 1] * (x - tx[n - 1]), tdz[n - 1]
    i = np.searchsorted(tx, x) - 1
    h = tx[i + 1] - tx[i]
    t = (x - tx[i]) / h
    t2 = t * t
    t3 = t2 * t
    z0, z1, m0, m1 = tz[i], tz[i + 1], tdz[i], tdz[i + 1]
    val = ((2 * t3 - 3 * t2 + 1) * z0 + (t3 - 2 * t2 + t) * h * m0
           + (3 * t2 - 2 * t3) * z1 + (t3 - t2) * h * m1)
    der = ((6 * t2 - 6 * t) * (z0 - z1) / h + (3 * t2 - 4 * t + 1) * m0
           + (3 * t2 - 2 * t) * m1)
    return val, der


@njit(cache=True)
def _heights(tx, tz, tdz, xs, out_h, out_s):
    for i in range(xs.shape[0]):
        out_h[i], out_s[i] = height_slope(tx, tz, tdz, xs[i])


@dataclass(frozen=True)
class Profile:
    """The floor z = h(x) [m] as knots (x, h, h'); no knots is flat ground."""

    x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    spec: str = "flat"

    @property
    def flat(self) -> bool:
        return len(self.x) == 0

    @property
    def extent(self) -> tuple[float, float]:
        """x range the profile is defined on (infinite for flat ground) [m]."""
        if self.flat:
            return (-math.inf, math.inf)
        return (float(self.x[0]), float(self.x[-1]))

    def covers(self, lo: float, hi: float) -> bool:
        a, b = self.extent
        return a <= lo and hi <= b

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(knots, heights, slopes) as contiguous float arrays for compiled code."""
        return self.x, self.z, self.dz

    def height(self, x) -> np.ndarray:
        return self.evaluate(x)[0]

    def slope(self, x) -> np.ndarray:
        return self.evaluate(x)[1]

    def evaluate(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(h, h') at the points x (any shape)."""
        xs = np.asarray(x, float)
        flat = np.ascontiguousarray(xs.ravel())
        h, s = np.empty_like(flat), np.empty_like(flat)
        _heights(self.x, self.z, self.dz, flat, h, s)
        return h.reshape(xs.shape), s.reshape(xs.shape)

    def crop(self, lo: float, hi: float) -> "Profile":
        """The part of the profile over [lo, hi] (with the knots just outside)."""
        if self.flat:
            return self
        i0 = max(0, int(np.searchsorted(self.x, lo, side="right")) - 1)
        i1 = min(len(self.x), int(np.searchsorted(self.x, hi, side="left")) + 1)
        if i1 - i0 < 2:
            i0, i1 = max(0, min(i0, len(self.x) - 2)), max(2, min(i1, len(self.x)))
        sl = slice(i0, i1)
        return Profile(self.x[sl], self.z[sl], self.dz[sl], self.spec)

    def describe(self) -> dict[str, str]:
        """The profile as text, enough to build it again (``from_description``): a
        rough profile by its spec and extent, any other by its points."""
        if self.flat:
            return {"spec": "flat"}
        d = {"spec": self.spec, "lo": repr(float(self.x[0])), "hi": repr(float(self.x[-1]))}
        if not self.spec.startswith("rough:"):
            d["x"] = " ".join(repr(float(v)) for v in self.x)
            d["z"] = " ".join(repr(float(v)) for v in self.z)
        return d

    def bounds(self) -> tuple[float, float]:
        """(an upper bound of |h'|, the largest |h''|) over all x (0, 0 when flat): the
        exact solver's touchdown search (integrator._foot_curv). On each cubic h'' is
        linear, so largest at a knot, and |h'| is at most its larger end value plus
        half the interval times that."""
        if self.flat:
            return 0.0, 0.0
        w = np.diff(self.x)
        dz = np.diff(self.z) / w
        m0, m1 = self.dz[:-1], self.dz[1:]
        c0 = np.abs(6 * dz - 4 * m0 - 2 * m1) / w
        c1 = np.abs(-6 * dz + 2 * m0 + 4 * m1) / w
        curv = np.maximum(c0, c1)
        slope = np.maximum(np.abs(m0), np.abs(m1)) + 0.5 * w * curv
        return float(max(slope.max(), np.abs(self.dz).max())), float(curv.max())

    def steepest(self) -> tuple[float, float]:
        """(largest |h'| at the knots, where)."""
        if self.flat:
            return 0.0, 0.0
        i = int(np.argmax(np.abs(self.dz)))
        return float(abs(self.dz[i])), float(self.x[i])


FLAT = Profile()


# -- rough ground ----------------------------------------------------------------------
@dataclass(frozen=True)
class RoughSpec:
    """A seeded Gaussian-correlated profile (see the module docstring)."""

    sigma: float          # height standard deviation [m]
    corr: float           # correlation length [m]
    seed: int

    def __post_init__(self) -> None:
        for name in ("sigma", "corr"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise InputError(f"terrain {name} must be a finite number, got {v!r}")
        if self.sigma < 0:
            raise InputError(f"terrain sigma={self.sigma:g} m must not be negative")
        if not self.corr > 0:
            raise InputError(f"terrain corr={self.corr:g} m must be positive")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise InputError(f"terrain seed must be a non-negative integer, got {self.seed!r}")
        if self.sigma / self.corr > MAX_RMS_SLOPE:
            raise InputError(
                f"terrain sigma={self.sigma:g} m with corr={self.corr:g} m has an rms slope "
                f"of {self.sigma / self.corr:.3g}, above {MAX_RMS_SLOPE:g}: its risers "
                "would be steep enough for a tip to meet them from the side; use a larger "
                f"corr (at least {self.sigma / MAX_RMS_SLOPE:g} m) or a smaller sigma")

    @property
    def flat(self) -> bool:
        return self.sigma == 0

    def text(self) -> str:
        return f"rough:sigma={self.sigma:g},corr={self.corr:g},seed={self.seed}"

    def with_seed(self, seed: int) -> "RoughSpec":
        return RoughSpec(self.sigma, self.corr, int(seed))

    def with_sigma(self, sigma: float) -> "RoughSpec":
        return RoughSpec(float(sigma), self.corr, self.seed)

    def profile(self, lo: float, hi: float) -> Profile:
        """The profile on [lo, hi] (at least; knots on the global grid)."""
        if self.flat:
            return FLAT
        dx = self.corr / KNOTS_PER_CORR
        i0, i1 = math.floor(lo / dx), math.ceil(hi / dx)
        x = np.arange(i0, i1 + 1) * dx
        z, dz = _rough_values(self.sigma, self.corr, self.seed, x)
        return Profile(x, z, dz, self.text())

    def conditioned(self, lo: float, hi: float, points) -> Profile:
        """A draw of the process on [lo, hi] that passes through ``points``, each
        (x, height, slope): this seed's profile corrected by the Gaussian process's
        conditional mean (Matheron's rule), an exact sample of the ground given its
        heights and slopes there (the Markov chain's ground ahead of a state)."""
        base = self.profile(lo, hi)
        xs = np.array([pt[0] for pt in points], float)
        want = np.concatenate([[pt[1] for pt in points], [pt[2] for pt in points]])
        h0, s0 = base.evaluate(xs)
        gap = want - np.concatenate([h0, s0])
        n = len(xs)
        # covariances of (h(x_i), h'(x_i)) among themselves, and of h(x), h'(x) with them
        ell2 = self.corr ** 2
        d = xs[:, None] - xs[None, :]
        k = np.exp(-0.5 * d * d / ell2)
        cov = np.block([[k, k * d / ell2], [-k * d / ell2, k * (1 / ell2 - d * d / ell2 ** 2)]])
        w = np.linalg.solve(cov * self.sigma ** 2, gap)
        dx = base.x[:, None] - xs[None, :]
        kx = np.exp(-0.5 * dx * dx / ell2) * self.sigma ** 2
        # h(x) with h(x_i): kx; h(x) with h'(x_i): kx dx / ell2; and their x-derivatives
        z = base.z + kx @ w[:n] + (kx * dx / ell2) @ w[n:]
        dz = (base.dz + (-kx * dx / ell2) @ w[:n]
              + (kx * (1 / ell2 - dx * dx / ell2 ** 2)) @ w[n:])
        return Profile(base.x, z, dz, self.text() + " (conditioned)")


def _weights(seed: int, j0: int, j1: int) -> np.ndarray:
    """Standard normal weights of bumps j0..j1 (inclusive), block by block."""
    b0, b1 = j0 // BUMP_BLOCK, j1 // BUMP_BLOCK
    parts = []
    for b in range(b0, b1 + 1):
        key = 2 * b if b >= 0 else -2 * b - 1      # blocks left of zero too
        parts.append(np.random.default_rng((STREAM, seed, key)).standard_normal(BUMP_BLOCK))
    w = np.concatenate(parts)
    return w[j0 - b0 * BUMP_BLOCK:j1 - b0 * BUMP_BLOCK + 1]


def _rough_values(sigma: float, corr: float, seed: int, x: np.ndarray):
    """Heights and slopes of the rough process at the points x (sorted)."""
    s = corr / math.sqrt(2.0)                     # bump width
    dw = BUMP_SPACING * corr
    # unit variance: the bump sum's variance is sqrt(pi) s / dw per unit weight variance
    amp = sigma * math.sqrt(dw / (math.sqrt(math.pi) * s))
    reach = BUMP_REACH * s
    j0 = math.floor((x[0] - reach) / dw)
    j1 = math.ceil((x[-1] + reach) / dw)
    w = _weights(seed, j0, j1)
    z, dz = _bump_sum(x, w, j0, dw, s, int(math.ceil(reach / dw)))
    return amp * z, amp * dz


@njit(cache=True)
def _bump_sum(x, w, j0, dw, s, reach):
    """Sum of the bumps w_j exp(-(x - j dw)^2 / (2 s^2)) within ``reach`` bumps of each
    point, and its derivative. Along a point's bumps the exponentials follow
    exp(-(d0 - m dw)^2 / 2s^2) = exp(-d0^2 / 2s^2) B^m C_m with B = exp(d0 dw / s^2) and
    C_m = exp(-(m dw)^2 / 2s^2): two exponentials a point instead of one a bump."""
    z, dz = np.zeros_like(x), np.zeros_like(x)
    c = np.exp(-0.5 * (np.arange(2 * reach + 2) * dw / s) ** 2)
    inv_s2 = 1.0 / (s * s)
    last = j0 + w.shape[0] - 1
    for i in range(x.shape[0]):
        near = int(math.floor(x[i] / dw))
        lo, hi = max(near - reach, j0), min(near + reach + 1, last)
        d0 = x[i] - lo * dw
        a = math.exp(-0.5 * d0 * d0 * inv_s2)
        b = math.exp(d0 * dw * inv_s2)
        bm = 1.0
        for m in range(hi - lo + 1):
            g = w[lo + m - j0] * a * bm * c[m]
            z[i] += g
            dz[i] -= g * (d0 - m * dw) * inv_s2
            bm *= b
    return z, dz


# -- profile files ----------------------------------------------------------------------
@dataclass(frozen=True)
class FileSpec:
    """A profile read from a CSV file of points (x, z)."""

    path: str

    flat = False

    def text(self) -> str:
        return f"file:{self.path}"

    def profile(self, lo: float = -math.inf, hi: float = math.inf) -> Profile:
        return read_profile(self.path)


def _slopes(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Three-point slopes at the points (one-sided at the ends)."""
    h = np.diff(x)
    delta = np.diff(z) / h
    m = np.empty_like(z)
    m[0], m[-1] = delta[0], delta[-1]
    m[1:-1] = (h[1:] * delta[:-1] + h[:-1] * delta[1:]) / (h[:-1] + h[1:])
    return m


def read_profile(path: str) -> Profile:
    """The profile of a CSV file; bad files raise InputError naming the problem."""
    where = f"terrain file {path}"
    if not os.path.isfile(path):
        raise InputError(f"{where} does not exist")
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"{where} cannot be read: {e}") from None
    reader = csv.reader(io.StringIO(text))
    xs, zs = [], []
    for r in reader:
        n = reader.line_num
        if not r or not any(c.strip() for c in r):
            continue                                   # blank lines
        if not xs and [c.strip().lower() for c in r] == ["x", "z"]:
            continue                                   # the header
        if len(r) != 2:
            raise InputError(f"{where}, line {n}: expected two columns x,z, got {len(r)}")
        try:
            x, z = float(r[0]), float(r[1])
        except ValueError:
            raise InputError(f"{where}, line {n}: {','.join(r)!r} is not two numbers") \
                from None
        if not (math.isfinite(x) and math.isfinite(z)):
            raise InputError(f"{where}, line {n}: {','.join(r)!r} is not finite")
        xs.append(x)
        zs.append(z)
    if len(xs) < MIN_FILE_POINTS:
        raise InputError(f"{where} has {len(xs)} points; a profile needs at least "
                         f"{MIN_FILE_POINTS}")
    x, z = np.array(xs), np.array(zs)
    bad = np.flatnonzero(np.diff(x) <= 0)
    if len(bad):
        raise InputError(f"{where}: x must increase strictly, but x = {x[bad[0] + 1]:g} "
                         f"follows x = {x[bad[0]]:g}")
    p = Profile(x, z, _slopes(x, z), f"file:{path}")
    # the steepest point of a C1 cubic between knots is at most 1.5 times the chord
    # slope; check the chords and the knot slopes
    chord = np.abs(np.diff(z) / np.diff(x))
    steep = max(float(chord.max()), p.steepest()[0])
    if steep > MAX_PROFILE_SLOPE:
        i = int(np.argmax(chord))
        raise InputError(f"{where} rises at a slope of {steep:.3g} near x = {x[i]:g} m, "
                         f"steeper than {MAX_PROFILE_SLOPE:.3g} (tan(pi/8)): a tip could "
                         "meet that face from the side")
    return p


# -- specs ----------------------------------------------------------------------------
TerrainSpec = RoughSpec | FileSpec


def parse_terrain(text: str) -> TerrainSpec:
    """``rough:sigma=S,corr=C,seed=N`` or ``file:PROFILE.csv`` (see the module
    docstring); malformed text raises InputError with the reason."""
    kind, sep, rest = str(text).partition(":")
    kind = kind.strip()
    if not sep or kind not in ("rough", "file"):
        raise InputError(f"malformed --terrain {text!r}: expected "
                         "rough:sigma=S,corr=C,seed=N or file:PROFILE.csv")
    if kind == "file":
        if not rest.strip():
            raise InputError(f"malformed --terrain {text!r}: no file after 'file:'")
        spec = FileSpec(rest.strip())
        read_profile(spec.path)      # a bad file is bad input before any work
        return spec
    values: dict[str, str] = {}
    for item in rest.split(","):
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq or not name or not value.strip():
            raise InputError(f"malformed --terrain {text!r}: expected NAME=VALUE items "
                             "sigma, corr, seed separated by commas")
        if name not in ("sigma", "corr", "seed"):
            raise InputError(f"--terrain {text!r}: unknown item {name!r}; known: sigma, "
                             "corr, seed")
        if name in values:
            raise InputError(f"--terrain {text!r}: {name} is given twice")
        values[name] = value.strip()
    if "sigma" not in values:
        raise InputError(f"--terrain {text!r}: sigma is missing")

    def number(name: str, default: float) -> float:
        if name not in values:
            return default
        try:
            v = float(values[name])
        except ValueError:
            raise InputError(f"--terrain {name}: {values[name]!r} is not a number") from None
        if not math.isfinite(v):
            raise InputError(f"--terrain {name}: {values[name]!r} is not a finite number")
        return v

    seed_text = values.get("seed", str(DEFAULT_SEED))
    try:
        seed = int(seed_text)
    except ValueError:
        raise InputError(f"--terrain seed: {seed_text!r} is not an integer") from None
    return RoughSpec(number("sigma", 0.0), number("corr", DEFAULT_CORR), seed)


def from_description(d: dict[str, str]) -> Profile:
    """The profile that ``Profile.describe`` wrote (InputError if it cannot be read)."""
    try:
        if d.get("spec", "flat") == "flat":
            return FLAT
        if "x" in d:
            x = np.array([float(v) for v in d["x"].split()])
            z = np.array([float(v) for v in d["z"].split()])
            return Profile(x, z, _slopes(x, z), d["spec"])
        spec = parse_terrain(d["spec"])
        return spec.profile(float(d["lo"]), float(d["hi"])).crop(float(d["lo"]),
                                                                  float(d["hi"]))
    except (KeyError, ValueError, IndexError) as e:
        raise InputError(f"terrain description {d.get('spec')!r} cannot be read: {e}") \
            from None


def ground(spec: "TerrainSpec | Profile | None", L: float, duration: float | None = None,
           steps: int | None = None) -> Profile:
    """The ground of a walk from the default start (foot 1A at x = 0) on ``spec`` (None:
    flat): a file's profile as it is; a rough profile built far enough for ``duration``
    seconds (WALK_SPEED_BOUND) or ``steps`` steps (STEP_BOUND_L L each) of walking, L the
    limb half length [m]. A Profile is the ground as it is."""
    if isinstance(spec, Profile):
        return spec
    if spec is None or spec.flat:
        return FLAT
    if isinstance(spec, FileSpec):
        return spec.profile()
    return spec.profile(*_walk_extent(L, duration, steps))


def _walk_extent(L: float, duration: float | None, steps: int | None) -> tuple:
    """(lo, hi) [m] of ``ground``'s rough profile."""
    reach = []
    if duration is not None:
        reach.append(WALK_SPEED_BOUND * duration)
    if steps is not None:
        reach.append(STEP_BOUND_L * L * (steps + 1))
    if not reach:
        raise ValueError("ground() needs a duration or a number of steps")
    return -2 * L - WALK_MARGIN, min(reach) + 2 * L + WALK_MARGIN


class GroundAhead:
    """``ground(spec, L, steps=steps)`` of a rough spec, built only as far ahead as the
    walk on it has come (``reach``, asked by hybrid.walk before every phase): an MFPT
    trial's ground is built for its longest walk, and most trials fail within a few
    metres of the start.

    The profile always starts where ``ground``'s does and is rebuilt longer (at least
    twice as long) when the walker's furthest limb centre comes within ``margin`` of
    its end: four limb lengths L (no foot is farther than 3 L ahead of a limb centre
    during a phase), ``WALK_MARGIN`` (a flight) and the bump reach (the knots near a
    profile's end, whose bumps are cut off there). So every height the walk reads is
    one of ``ground``'s own knots, the same numbers, and the walk is the same walk; the
    last extension is ``ground``'s whole profile, so a walk that leaves it ends as
    there (``WalkResult.off_profile``)."""

    def __init__(self, spec: RoughSpec, L: float, steps: int):
        self.spec = spec
        self.lo, self.hi = _walk_extent(L, None, steps)
        self.margin = 2 * STEP_BOUND_L * L + WALK_MARGIN + BUMP_REACH * spec.corr
        hi = min(self.hi, 2 * self.margin)
        self.profile = spec.profile(self.lo, hi)
        self.whole = hi >= self.hi

    def reach(self, x: float) -> Profile:
        """The profile, built on if the limb centre farthest ahead, at x [m], is within
        ``margin`` of its end."""
        end = float(self.profile.x[-1])
        if self.whole or x + self.margin <= end:
            return self.profile
        hi = min(self.hi, max(x + 2 * self.margin, self.lo + 2 * (end - self.lo)))
        self.profile = self.spec.profile(self.lo, hi)
        self.whole = hi >= self.hi
        return self.profile


def check_walked(profile: Profile, off: tuple | None) -> None:
    """Raise the bad-input error of a walk that went past its profile's ends (``off``:
    (t, x) where it did, None if it did not): the profile is too short for the walk,
    which is no failure of the walker."""
    if off is not None:
        t, x = off
        lo, hi = profile.extent
        raise InputError(f"the terrain {profile.spec} covers x in [{lo:g}, {hi:g}] m; the "
                         f"walk reached x = {x:.4g} m at t = {t:.4g} s: the profile is too "
                         "short for this walk")


def lift_onto(profile: Profile, q: np.ndarray, feet_xz: np.ndarray, stance: int = 0):
    """q (paper coordinates) raised by the ground's height under foot ``stance``, so
    that the walker stands on the profile as it stood on the flat floor; ``feet_xz``
    (8, 2): the feet at q on the flat floor. Refuses a start with another foot below
    the ground or off the profile (InputError)."""
    if profile.flat:
        return q
    x = feet_xz[:, 0]
    if not profile.covers(float(x.min()), float(x.max())):
        a, b = profile.extent
        raise InputError(f"the terrain {profile.spec} covers x in [{a:g}, {b:g}] m, not "
                         f"the start, whose feet span [{x.min():.3g}, {x.max():.3g}] m")
    h = profile.height(x)
    lift = float(h[stance])
    gap = feet_xz[:, 1] + lift - h
    others = [k for k in range(len(x)) if k != stance]
    k = min(others, key=lambda k: gap[k])
    if gap[k] <= 0:
        raise InputError(f"the terrain {profile.spec} is above foot {k} of the start "
                         f"({-gap[k] * 1e3:.3g} mm): the walker cannot stand there")
    q = np.array(q, float)
    q[1::3] += lift
    return q
