"""Interpolation of set-valued functions from 1D sections: the paper's figures as asserted rates."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from reconstruct import IntervalSet, analytic, hausdorff
from reconstruct.interpolation import _graph, _significant_chains, interpolate_sections


def chebyshev(n, a=-1.0, b=1.0):
    """The n + 1 roots of the Chebyshev polynomial of degree n + 1, increasing."""
    t = np.cos((2 * np.arange(n + 1) + 1) * np.pi / (2 * (n + 1)))[::-1]
    return 0.5 * (a + b) + 0.5 * (b - a) * t


def maximum_error(shape, F, count):
    """The paper's Maximum Error: the largest exact Hausdorff distance at equidistant points."""
    return max(hausdorff(shape.at(v), F(v)) for v in np.linspace(*shape.domain, count))


def sampled(shape, x):
    return [shape.at(v) for v in x]


def observed_order(delta, error):
    return np.polyfit(np.log(delta), np.log(error), 1)[0]


def assert_boundaries_interpolate(F, x, samples, tol):
    """F~(x_i) is the sample by construction; its boundary functions must pass through the sample's ends too.

    ``tol``: per sample (a float for all).
    """
    sets = [IntervalSet(s) for s in samples]
    tol = np.broadcast_to(np.asarray(tol, dtype=np.float64), (len(sets),))
    lower, upper, holes = F.boundary_values(np.asarray(x, dtype=np.float64))
    assert (np.abs(lower - [s.intervals[0, 0] for s in sets]) <= tol).all(), lower
    assert (np.abs(upper - [s.intervals[-1, 1] for s in sets]) <= tol).all(), upper
    for hole, (_, g, h) in zip(F.holes, holes):
        first, last = hole.samples
        for i in range(first, last + 1):  # (g, h) is one of the gaps of sample i
            gaps = sets[i].holes()
            assert np.abs(gaps - [g[i], h[i]]).max(axis=1).min() <= tol[i], (i, g[i], h[i], gaps)


# -- input checks ----------------------------------------------------------------


@pytest.mark.parametrize("x, samples, kwargs, match", [
    ([0, 0, 1], [[(0, 1)]] * 3, {}, "strictly increasing: x\\[1\\]"),
    ([0, np.nan], [[(0, 1)]] * 2, {}, "x\\[1\\] is not finite"),
    ([], [], {}, "x must be a 1D array of positions"),
    ([0, 1], [[(0, 1)]] * 3, {}, "2 positions but 3 samples"),
    ([0, 1], [[(0, 1)], [(2, 1)]], {}, "sample 1: .*left > right"),
    ([0, 1], [[(0, 1)], []], {}, "sample 1: .*no interval"),
    ([0, 1], [[(0, 1)]] * 2, {"method": "kriging"}, "unknown method 'kriging'"),
    ([0, 1], [[(0, 1)]] * 2, {"k": 1}, "k must be an integer of at least 2"),
    ([0, 1], [[(0, 1)]] * 2, {"r": 0}, "r must be a positive integer"),
    ([0, 1], [[(0, 1)]] * 2, {"domain": (0.5, 1)}, "must contain every x"),
])
def test_bad_input_is_named(x, samples, kwargs, match):
    with pytest.raises(ValueError, match=match):
        interpolate_sections(x, samples, **kwargs)


def test_evaluation_outside_the_domain_is_an_error():
    F = interpolate_sections([0, 1], [[(0, 1)], [(0, 2)]])
    assert F(0.5).equals(IntervalSet([(0, 1.5)]), tol=1e-12)
    with pytest.raises(ValueError, match="x = 1.5 is outside the domain"):
        F(1.5)


# -- the interpolation property --------------------------------------------------


@pytest.mark.parametrize("method", ["metric-polynomial", "spline", "holder"])
@pytest.mark.parametrize("name", sorted(analytic.SHAPES_2D))
def test_interpolates_the_samples(method, name):
    shape = analytic.shape2d(name)
    x = chebyshev(30) if method == "metric-polynomial" else np.linspace(-1, 1, 31)
    samples = sampled(shape, x)
    F = interpolate_sections(x, samples, method, domain=shape.domain)
    for v, s in zip(x, samples):
        assert F(v).equals(s, tol=1e-9), (v, F(v), s)
    assert_boundaries_interpolate(F, x, samples, 1e-9)


@st.composite
def random_stacks(draw):
    count = draw(st.integers(2, 12))
    samples = []
    for _ in range(count):
        ends = sorted(draw(st.lists(st.floats(-10, 10, allow_nan=False), min_size=2, max_size=8, unique=True)))
        ends = ends[: len(ends) // 2 * 2]
        samples.append(list(zip(ends[0::2], ends[1::2])))
    steps = draw(st.lists(st.floats(0.1, 2.0), min_size=count - 1, max_size=count - 1))
    return np.concatenate([[0.0], np.cumsum(steps)]), samples


@settings(max_examples=60, deadline=None)
@given(random_stacks(), st.sampled_from(["metric-polynomial", "spline", "holder"]))
# found by hypothesis: a hole 5e-126 wide, whose cubics met at its own sample
@example(stack=(np.arange(10.0), [[(0.0, 1.0)], [(-1.0, -5.225086994414931e-126), (0.0, 1.0)],
                                  [(-1.0, -0.5), (0.0, 1.0)], [(-2.0, -1.0), (1.0, 2.0)],
                                  [(0.0, 0.25), (1.0, 2.0)]] + [[(0.0, 1.0)]] * 5), method="spline")
def test_any_samples_give_a_set_valued_interpolant(stack, method):
    """Samples of any topology, well or badly resolved: defined values that interpolate."""
    x, samples = stack
    F = interpolate_sections(x, samples, method, k=2, r=2)
    for v, s in zip(x, samples):
        assert F(v).equals(IntervalSet(s), tol=1e-7 * (1 + np.abs(np.array(s)).max()))
    assert_boundaries_interpolate(F, x, samples, [1e-7 * (1 + np.abs(np.array(s)).max()) for s in samples])
    between = F(0.5 * (x[:-1] + x[1:]))
    assert all(isinstance(v, IntervalSet) for v in between)


# -- §3: significant metric chains, the polynomial interpolant at Chebyshev points ---------


def test_tree_holds_the_significant_chains_and_they_are_metric_chains():
    shape = analytic.shape2d("three-holes")
    x = chebyshev(20)
    samples = sampled(shape, x)
    layers, edges = _graph(samples)
    tree = _significant_chains(samples, layers, edges, 10_000)
    # one chain per boundary: the two of the graph and two per hole
    assert len(tree) == 2 + 2 * 3
    for chain in tree:
        for i in range(len(x) - 1):
            a, b = chain[i], chain[i + 1]
            # (a, b) is a metric pair of F(x_i), F(x_i+1) (2.2), checked by brute force
            near_b = abs(abs(a - b) - samples[i + 1].distance(a)) <= 1e-12
            near_a = abs(abs(a - b) - samples[i].distance(b)) <= 1e-12
            assert samples[i].contains(a) and samples[i + 1].contains(b) and (near_a or near_b)
    F = interpolate_sections(x, samples, "metric-polynomial", domain=shape.domain)
    for name, chain in F.chains.items():
        assert any(np.array_equal(chain, c) for c in tree), name
    # the APCTs: one sample outside each hole, halfway across it
    assert len(F.pcts) == 6
    assert np.abs(F.pcts[:, 1] - shape.pcts[:, 1]).max() < 0.05


def test_extension_without_the_tree_gives_the_same_chains():
    """Past the chain limit the boundaries are extended as in Theorem 3.3's proof: the same chains."""
    shape = analytic.shape2d("three-holes")
    x = chebyshev(20)
    samples = sampled(shape, x)
    walked = interpolate_sections(x, samples, "metric-polynomial", domain=shape.domain).chains
    extended = interpolate_sections(x, samples, "metric-polynomial", domain=shape.domain, chain_limit=0).chains
    for name in walked:
        np.testing.assert_array_equal(walked[name], extended[name])


def test_three_holes_error_decays_like_log_n_over_n():
    """The paper's Fig. 2: Maximum Error / (log N / N) bounded for N = 10 ... 80 (2N points)."""
    shape = analytic.shape2d("three-holes")
    ratios, errors = [], []
    for n in range(10, 81, 10):
        x = chebyshev(n)
        F = interpolate_sections(x, sampled(shape, x), "metric-polynomial", domain=shape.domain)
        errors.append(maximum_error(shape, F, 2 * n))
        ratios.append(errors[-1] / (np.log(n) / n))
    # measured 0.07 ... 0.18; the error sits at the PCTs, as the paper observes
    assert max(ratios) < 0.25, ratios
    assert errors[-1] < errors[0] / 5, errors


# -- §4: C⁴ boundaries, PCTs where cubics meet, not-a-knot splines ----------------------


def test_c4_hole_error_and_pct_error_are_fourth_order():
    """The paper's Figs. 4 and 5: Maximum Error / Δ⁴ and PCT error / Δ⁴ bounded; order >= 3.5."""
    shape = analytic.shape2d("c4-hole")
    exact = shape.pcts
    deltas, errors, pct_errors = [], [], []
    for n in (10, 15, 20, 30, 40, 60, 80, 100, 120, 160):
        x = np.linspace(-1, 1, n)
        F = interpolate_sections(x, sampled(shape, x), "spline")
        deltas.append(2 / (n - 1))
        errors.append(maximum_error(shape, F, 400))
        pct_errors.append(np.hypot(*(F.pcts - exact).T).max())
    deltas, errors, pct_errors = map(np.array, (deltas, errors, pct_errors))
    # measured: error / Δ⁴ in 0.15 ... 5.7, PCT error / Δ⁴ in 0.004 ... 5.0 (it depends on where the
    # PCT falls between samples), orders 3.91 and 3.71
    assert (errors / deltas**4).max() < 8
    assert (pct_errors / deltas**4).max() < 8
    assert observed_order(deltas, errors) >= 3.5
    assert observed_order(deltas, pct_errors) >= 3.5


def test_several_separated_holes_are_fitted_apart():
    """§4.5: F_A's three holes (two share their interval) by the spline method, at fourth order."""
    shape = analytic.shape2d("three-holes")
    deltas, errors = [], []
    for n in (41, 61, 81, 121, 161):
        x = np.linspace(-1, 1, n)
        F = interpolate_sections(x, sampled(shape, x), "spline")
        assert len(F.holes) == 3
        deltas.append(2 / (n - 1))
        errors.append(maximum_error(shape, F, 400))
    assert observed_order(deltas, errors) >= 3.5, errors


def test_cubic_pct_falls_back_to_the_outside_estimate_for_short_holes():
    """Fewer than four samples in the hole: the §3 estimate, halfway across, one sample out."""
    x = np.linspace(0, 4, 5)
    samples = [[(0, 4)], [(0, 1.9), (2.1, 4)], [(0, 1.8), (2.2, 4)], [(0, 1.9), (2.1, 4)], [(0, 4)]]
    F = interpolate_sections(x, samples, "spline")
    np.testing.assert_allclose(F.pcts, [[0, 2], [4, 2]])


# -- §5: holes of Hölder type -------------------------------------------------------


def test_elliptic_hole_pct_and_error_orders():
    """The paper's Figs. 9 and 10 (s = 3, r = 4, k = 2, 3, 4).

    The PCT error decays faster as k grows (Proposition 5.2: Δ^(k - 1/2)) and
    the interpolation error at least at the order of Theorem 5.4,
    min(r/2 + 1/2, s, k/2).
    """
    shape = analytic.shape2d("elliptic-hole")
    exact = shape.pcts
    counts = (32, 42, 62, 82, 122, 162)
    deltas = np.array([2 / (n - 1) for n in counts])
    pct_orders, error_orders = [], []
    for k in (2, 3, 4):
        errors, pct_errors = [], []
        for n in counts:
            x = np.linspace(-1, 1, n)
            F = interpolate_sections(x, sampled(shape, x), "holder", k=k, r=4)
            errors.append(maximum_error(shape, F, 400))
            pct_errors.append(np.hypot(*(F.pcts - exact).T).max())
        pct_orders.append(observed_order(deltas, pct_errors))
        error_orders.append(observed_order(deltas, errors))
        assert pct_orders[-1] >= k - 0.5 - 0.25, (k, pct_orders)
        assert error_orders[-1] >= min(4 / 2 + 0.5, 3, k / 2), (k, error_orders)
    # measured over these N: PCT orders 1.46, 2.53, 3.77; error orders 1.40, 3.01, 3.80
    assert pct_orders[0] < pct_orders[1] < pct_orders[2]


def test_holder_beats_spline_on_the_elliptic_hole():
    shape = analytic.shape2d("elliptic-hole")
    x = np.linspace(-1, 1, 82)
    samples = sampled(shape, x)
    spline = maximum_error(shape, interpolate_sections(x, samples, "spline"), 400)
    holder = maximum_error(shape, interpolate_sections(x, samples, "holder", k=4), 400)
    assert holder < spline / 10, (holder, spline)


def test_hole_open_at_an_end_reaches_the_end():
    """A hole present in the first sample has no PCT there and runs to the start."""
    shape = analytic.shape2d("elliptic-hole")
    x = np.linspace(0, 1, 41)
    # measured 0.055 (spline, the sqrt(x - c) opening) and 2e-5 (holder)
    for method, tolerance in (("spline", 0.07), ("holder", 1e-4)):
        F = interpolate_sections(x, sampled(shape, x), method)
        (hole,) = F.holes
        assert hole.left_pct is None and hole.start == 0.0
        assert hole.right_pct is not None
        assert abs(hole.right_pct[0] - 0.5) < 1e-3
        assert max(hausdorff(shape.at(v), F(v)) for v in np.linspace(0, 1, 200)) < tolerance


def test_where_the_set_vanishes_past_the_samples_its_end_is_located():
    """``empty_at``: a half-disk of radius 0.95 sampled up to 0.875 and empty at 1.

    The Hölder method puts the end where the boundaries meet (measured
    0.9555); the spline's cubics find no crossing there (the boundaries meet
    at a vertical tangent) and it falls back to the empty section (§3).
    """
    x = np.arange(8) * 0.125
    half_width = np.sqrt(0.95**2 - x**2)
    samples = [[(-w, w)] for w in half_width]
    holder = interpolate_sections(x, samples, "holder", empty_at=(None, 1.0))
    assert abs(holder.ends[1][0] - 0.95) < 0.01 and holder.domain == (0.0, holder.ends[1][0])
    spline = interpolate_sections(x, samples, "spline", empty_at=(None, 1.0))
    assert spline.ends[1][0] == 1.0
    with pytest.raises(ValueError, match="outside the domain"):
        holder(0.97)
    with pytest.raises(ValueError, match="empty_at .* must lie outside the samples"):
        interpolate_sections(x, samples, "holder", empty_at=(None, 0.5))
    with pytest.raises(ValueError, match="empty_at needs the spline or holder method"):
        interpolate_sections(x, samples, "metric-polynomial", empty_at=(None, 1.0))

