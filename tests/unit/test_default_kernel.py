"""The default model's compiled kernel: numba's on-disk cache is keyed on the defining file
only, so the digest of the kernel's compiled dependencies must be written into
default_kernel.py (a change there then changes that file and invalidates its cache)."""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from planner.error_model import default_kernel, inner_rule, normal_kernel, sensor_sides


def _digest(*mods) -> str:
    h = hashlib.sha256()
    for mod in mods or (normal_kernel, sensor_sides, inner_rule):
        h.update(Path(mod.__file__).read_bytes())
    return h.hexdigest()


def test_kernel_sources_digest_is_current():
    assert default_kernel.KERNEL_SOURCES_DIGEST == _digest(), (
        "planner/error_model/normal_kernel.py, sensor_sides.py or inner_rule.py changed: set KERNEL_SOURCES_DIGEST in "
        f"planner/error_model/default_kernel.py to {_digest()!r} (numba would keep the compiled kernel "
        "cached from the old sources otherwise)")
    # inner_rule's own compiled functions embed normal_kernel's
    assert inner_rule.NORMAL_KERNEL_DIGEST == _digest(normal_kernel), (
        f"planner/error_model/normal_kernel.py changed: set NORMAL_KERNEL_DIGEST in inner_rule.py to "
        f"{_digest(normal_kernel)!r}")


def test_pair_probability_takes_the_records():
    """One pair far from the sensor sides under a small rotation error: P(|eps| <= dL) is the
    kernel's mass within +-dL (the fast path), and nothing is lost."""
    d = 25.0
    Ca = np.array([-0.5, 0.0, 525.0])
    Cb = np.array([0.5, 0.0, 525.0])
    tz, wz = np.polynomial.hermite_e.hermegauss(3)
    gly, glwy = np.polynomial.legendre.leggauss(6)
    tab_x = np.zeros((32, 32))
    tab_w = np.zeros((32, 32))
    for n in range(1, 32):
        tab_x[n, :n], tab_w[n, :n] = np.polynomial.legendre.leggauss(n)
    rules = default_kernel.Rules(1e-4, 1e-4, 1e-4, tz, wz / wz.sum(), 10, gly, glwy, 6.0, 9, 5, tab_x, tab_w,
                                 5, 2.0, 5)
    sensor = default_kernel.Sensor(d, 2.56, 2.4)
    L = 0.05                                    # image length of the 1 mm segment at 500 mm (mm)
    sig = 0.002
    P, Pin = default_kernel.pair_probability(Ca, Cb, L, 0.004, sig, 0.0, 0.0, sensor, rules, np.empty(0))
    assert Pin == 1.0
    within = default_kernel.kernel_cdf(0.004, sig, 0.0, 0.0) - default_kernel.kernel_cdf(-0.004, sig, 0.0, 0.0)
    assert abs(P - within) < 1e-3


def test_the_error_models_import_numba_only_for_the_default_model():
    """planner.error_model.models without numba (about 0.5 s): the paper and Monte Carlo models
    do not need it; the default model (and a one-grid table) bring it."""
    import subprocess
    import sys

    probe = ("import sys; import planner.error_model.models as m; a = 'numba' in sys.modules; "
             "m.default_model; print(a, 'numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.split() == ["False", "True"], out.stdout + out.stderr


def test_pair_on_sensor_is_pair_probabilitys_pin():
    """pair_on_sensor (the lattice pairs' P(on the sensor), without the inner integral) gives the
    Pin of pair_probability, to the last bit off the fast path (1 on it, pair_probability 1 less
    the window tail), on pairs near the sensor sides
    (lost often, sometimes), far from them (1), and at a rotation sd of 0.055 rad."""
    from planner.error_model.default_moments import gauss_hermite, gauss_legendre, gauss_legendre_table
    rng = np.random.default_rng(4)
    d, hx, hy = 25.0, 2.56, 2.4
    sensor = default_kernel.Sensor(d, hx, hy)
    gly, glwy = gauss_legendre(6)
    pins = []
    for sd in (0.0173, 0.055):
        tz, wz = gauss_hermite(3)
        rules = default_kernel.Rules(sd, sd, sd, tz, wz, 10, gly, glwy, 6.0, 9, 5,
                                     *gauss_legendre_table(32), 5, 2.0, 5)
        for i in range(12):
            Z = rng.uniform(300, 2000)
            spread = 0.02 if i < 3 else 0.9                # the first three central and short: clear
            c = np.append(rng.uniform(-spread, spread, 2) * np.array([hx, hy]) * Z / d, Z)
            seg = rng.normal(0, 1, 3) * Z * (0.005 if i < 3 else 0.05)
            Ca, Cb = c - seg, c + seg
            xa, xb = d * Ca[:2] / (Ca[2] - d), d * Cb[:2] / (Cb[2] - d)
            L = float(np.hypot(*(xa - xb)))
            P, Pin = default_kernel.pair_probability(Ca, Cb, L, 0.02 * L, 0.002, 0.0, 0.0, sensor, rules,
                                                     np.empty(0))
            got = default_kernel.batch_probability(Ca[None], Cb[None], np.array([L]), np.array([0.02 * L]),
                                                   np.array([default_kernel.ON_SENSOR_ONLY], np.int8),
                                                   np.array([0.002]), np.zeros(1), np.zeros(1), sensor, rules,
                                                   np.zeros((1, 1)), np.full(1, -1, np.int64))
            pins.append(Pin)
            assert got[0][0] == 0.0
            if Pin < 1.0 - 1e-8:
                assert got[1][0] == Pin                     # the same nodes, breakpoints and sums
            else:
                assert abs(got[1][0] - Pin) < 1e-8
    pins = np.array(pins)
    assert np.any(pins > 1.0 - 1e-8) and np.any(pins < 0.5) and np.any((pins > 0.5) & (pins < 1.0 - 1e-8))


def test_ndtri_is_the_normal_quantile():
    """The kernel's quantile (AS 241) against scipy's, from the far tails (1e-300) through the
    centre; the Halley-refined one it replaced met 1e-15 too: P moved by at most 2e-14."""
    from scipy.special import ndtri as scipy_ndtri
    p = np.concatenate([10.0 ** -np.linspace(300, 1, 400), np.linspace(0.001, 0.999, 2001)])
    p = np.concatenate([p, 1.0 - p[p < 0.5]])
    p = p[(p > 0.0) & (p < 1.0)]
    got = np.array([normal_kernel.ndtri(float(x)) for x in p])
    ref = scipy_ndtri(p)
    assert np.all(np.abs(got - ref) <= 2e-15 * np.maximum(np.abs(ref), 1.0))
    assert normal_kernel.ndtri(0.0) == -40.0 and normal_kernel.ndtri(1.0) == 40.0


def test_angle_interval_is_the_feasible_arc_in_the_window():
    """sensor_sides.angle_interval (with its window bounds before the arc's trigonometry)
    against the feasible points of a fine grid over the window: the longest feasible run, empty
    when none, for windows under and over pi/2 and constraints that bind, cannot bind or
    exclude the whole window."""
    rng = np.random.default_rng(11)
    kinds = set()
    for _ in range(600):
        A, B = rng.normal(size=2) * 10.0 ** rng.uniform(-1, 4)
        W = float(rng.choice([0.05, 0.33, 1.0, 2.0]))
        K = float(rng.uniform(-1.2, 1.2) * np.hypot(A, B))
        lo, hi = sensor_sides.angle_interval(A, B, K, W)
        a = np.linspace(-W, W, 4001)
        ok = A * np.cos(a) + B * np.sin(a) <= K
        h = a[1] - a[0]
        if not ok.any():
            assert hi <= lo + 2 * h
            kinds.add("empty")
            continue
        edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
        runs = edges.reshape(-1, 2)                       # [start, end) of each feasible run
        s, e = runs[np.argmax(runs[:, 1] - runs[:, 0])]
        assert abs(lo - a[s]) <= 2 * h and abs(hi - a[e - 1]) <= 2 * h, (A, B, K, W, lo, hi)
        kinds.add("whole" if ok.all() else "part")
    assert kinds == {"empty", "whole", "part"}
