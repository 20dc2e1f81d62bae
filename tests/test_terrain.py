"""Terrain profiles (reference_solver/terrain.py): the rough process has the stated
statistics, a seed is the same ground whatever stretch is built, the interpolant is
the process, and bad specs and profile files are refused with one clear reason."""
from __future__ import annotations

import math

import numpy as np
import pytest

from reference_solver.errors import InputError
from reference_solver.terrain import (FLAT, FileSpec, RoughSpec, _rough_values,
                                      from_description, ground, parse_terrain,
                                      read_profile)

SIGMA, CORR = 0.004, 0.1


def test_rough_profile_has_the_stated_statistics():
    # 40 seeds x 200 m: about 80 000 correlation lengths, so the sample moments are
    # within a few percent of the process's
    zs, dzs, lag_products = [], [], []
    for seed in range(40):
        p = RoughSpec(SIGMA, CORR, seed).profile(0.0, 200.0)
        dx = p.x[1] - p.x[0]
        lag = int(round(CORR / dx))
        zs.append(p.z)
        dzs.append(p.dz)
        lag_products.append(p.z[:-lag] * p.z[lag:])
    z, dz = np.concatenate(zs), np.concatenate(dzs)
    assert abs(z.mean()) < 0.05 * SIGMA
    assert z.std() == pytest.approx(SIGMA, rel=0.03)
    # covariance sigma^2 exp(-d^2 / (2 corr^2)): rms slope sigma / corr, and at d = corr
    # the correlation is exp(-1/2)
    assert dz.std() == pytest.approx(SIGMA / CORR, rel=0.03)
    assert np.concatenate(lag_products).mean() / z.var() == pytest.approx(
        math.exp(-0.5), abs=0.03)


def test_same_seed_same_ground_whatever_stretch_is_built():
    spec = RoughSpec(SIGMA, CORR, 11)
    long = spec.profile(-5.0, 300.0)
    part = spec.profile(120.0, 125.0)
    i = int(np.argmin(np.abs(long.x - part.x[0])))
    assert np.array_equal(long.x[i:i + len(part.x)], part.x)
    assert np.array_equal(long.z[i:i + len(part.x)], part.z)
    assert np.array_equal(long.dz[i:i + len(part.x)], part.dz)
    other = RoughSpec(SIGMA, CORR, 12).profile(120.0, 125.0)
    assert np.max(np.abs(other.z - part.z)) > SIGMA
    # sigma only scales the ground
    double = RoughSpec(2 * SIGMA, CORR, 11).profile(120.0, 125.0)
    np.testing.assert_allclose(double.z, 2 * part.z, rtol=1e-12, atol=0)


def test_interpolant_is_the_process_between_knots():
    p = RoughSpec(SIGMA, CORR, 3).profile(0.0, 20.0)
    x = np.linspace(1.0, 19.0, 20001)
    h, s = p.evaluate(x)
    h_exact, s_exact = _rough_values(SIGMA, CORR, 3, x)
    assert np.max(np.abs(h - h_exact)) < 2e-6 * SIGMA      # docstring: 1e-6 sigma
    assert np.max(np.abs(s - s_exact)) < 1e-4 * SIGMA / CORR
    # and its slope is its derivative
    mid = 0.5 * (x[1:] + x[:-1])
    np.testing.assert_allclose(np.diff(h) / np.diff(x), p.slope(mid), atol=5e-6)


def test_sigma_zero_is_flat_and_ground_reaches_far_enough():
    assert parse_terrain("rough:sigma=0,corr=0.1,seed=4").flat
    assert ground(parse_terrain("rough:sigma=0"), 0.3, duration=10) is FLAT
    assert ground(None, 0.3, steps=5) is FLAT
    g = ground(RoughSpec(SIGMA, CORR, 1), 0.3, steps=100)
    assert g.extent[0] < -0.6 and g.extent[1] >= 100 * 2 * 0.3
    g = ground(RoughSpec(SIGMA, CORR, 1), 0.3, duration=20.0)
    assert g.extent[1] >= 3.0 * 20.0


def test_spec_parsing():
    s = parse_terrain("rough:sigma=0.003,corr=0.05,seed=9")
    assert (s.sigma, s.corr, s.seed) == (0.003, 0.05, 9)
    assert parse_terrain(s.text()) == s
    d = parse_terrain("rough:sigma=0.002")
    assert (d.corr, d.seed) == (0.1, 0)


@pytest.mark.parametrize("text, words", [
    ("bumpy:sigma=1", "malformed"),
    ("rough", "malformed"),
    ("rough:sigma", "malformed"),
    ("rough:sigma=0.01,width=2", "unknown item"),
    ("rough:sigma=0.01,sigma=0.02", "twice"),
    ("rough:corr=0.1", "sigma is missing"),
    ("rough:sigma=abc", "not a number"),
    ("rough:sigma=nan", "not a finite"),
    ("rough:sigma=-0.001", "must not be negative"),
    ("rough:sigma=0.001,corr=-0.1", "must be positive"),
    ("rough:sigma=0.001,corr=0", "must be positive"),
    ("rough:sigma=0.001,seed=-3", "non-negative integer"),
    ("rough:sigma=0.001,seed=1.5", "not an integer"),
    ("rough:sigma=0.05,corr=0.1", "rms slope"),
    ("file:", "no file"),
])
def test_bad_specs_are_refused_with_the_reason(text, words):
    with pytest.raises(InputError, match=words):
        parse_terrain(text)


def _write(tmp_path, text, name="p.csv"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_profile_file_round_trip(tmp_path):
    x = np.linspace(-1.0, 5.0, 61)
    z = 0.002 * np.sin(3 * x)
    path = _write(tmp_path, "x,z\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(x, z)))
    spec = parse_terrain(f"file:{path}")
    assert isinstance(spec, FileSpec)
    p = spec.profile()
    assert p.extent == (-1.0, 5.0)
    np.testing.assert_array_equal(p.height(x), z)         # through its points
    q = from_description(p.describe())
    np.testing.assert_array_equal(q.z, p.z)
    np.testing.assert_array_equal(q.dz, p.dz)


@pytest.mark.parametrize("text, words", [
    ("x,z\n0,0\n1,0\n2,abc\n3,0\n", "line 4.*not two numbers"),
    ("0,0\n1,0\n2\n3,0\n", "line 3.*two columns"),
    ("0,0\n1,inf\n2,0\n3,0\n", "line 2.*not finite"),
    ("0,0\n1,0\n2,0\n", "3 points"),
    ("0,0\n2,0\n1,0\n3,0\n", "increase strictly"),
    ("0,0\n1,0\n1.01,0.1\n3,0.1\n", "steeper"),
    ("\xff\xfe", "cannot be read|line|points"),
])
def test_bad_profile_files_are_refused_with_the_reason(tmp_path, text, words):
    path = tmp_path / "bad.csv"
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(InputError, match=words):
        read_profile(str(path))


def test_missing_profile_file(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        parse_terrain(f"file:{tmp_path / 'nope.csv'}")


def test_conditioned_ground_is_the_process_given_its_values():
    """Through the given points exactly; elsewhere the Gaussian process's conditional
    distribution: at 5 cm from a point held at (h, h') = (0, 0) the variance is
    sigma^2 (1 - k^2 - (d k / corr)^2), k = exp(-d^2 / (2 corr^2)) (3000 draws: the
    sample variance is within 8 % of it at 3 standard errors)."""
    spec = RoughSpec(SIGMA, CORR, 0)
    pts = [(0.0, 0.001, 0.02), (0.23, -0.004, -0.03)]
    c = spec.conditioned(-1.0, 2.0, pts)
    h, s = c.evaluate([0.0, 0.23])
    np.testing.assert_allclose(h, [0.001, -0.004], atol=1e-12)
    np.testing.assert_allclose(s, [0.02, -0.03], atol=1e-6)     # 0.23 is between knots
    d = 0.05
    vals = np.array([RoughSpec(SIGMA, CORR, seed).conditioned(-0.5, 0.8, [(0.0, 0.0, 0.0)])
                     .height(d) for seed in range(3000)])
    k = math.exp(-d * d / (2 * CORR ** 2))
    var = SIGMA ** 2 * (1 - k * k - (d * k / CORR) ** 2)
    assert abs(vals.mean()) < 3 * math.sqrt(var / len(vals))
    assert vals.var() == pytest.approx(var, rel=3 * math.sqrt(2 / len(vals)))


def test_profile_bounds_cover_its_slope_and_curvature():
    prof = RoughSpec(0.01, 0.1, 3).profile(0.0, 3.0)
    slope, curv = prof.bounds()
    x = np.linspace(prof.x[0] - 0.1, prof.x[-1] + 0.1, 200001)
    h, s = prof.evaluate(x)
    c = np.gradient(s, x)
    assert np.abs(s).max() <= slope
    assert np.abs(c[1:-1]).max() <= curv * (1 + 1e-3)
    assert np.abs(c[1:-1]).max() > 0.9 * curv
