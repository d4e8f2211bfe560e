"""The exact 1D core: IntervalSet, metric average, cancellation, Hausdorff.

The fast metric average is checked against a brute-force reference written
straight from Definition 1 of Baier, Dyn and Farkhi, and against the
closed-form holes of their Example 8.
"""

from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reconstruct import IntervalSet, cancel, hausdorff, metric_average, minkowski_average

RTOL = 1e-9


# --- brute-force references ------------------------------------------------


def _nearest_points(x, intervals):
    """All points of the union of ``intervals`` nearest to x (Π_B(x)), exactly.

    ``x`` and the result are Fractions: ties decide which images exist, so
    distances are compared without rounding.
    """
    best, points = None, []
    for lo, hi in intervals:
        p = min(max(x, lo), hi)
        d = abs(x - p)
        if best is None or d < best:
            best, points = d, [p]
        elif d == best and p not in points:
            points.append(p)
    return points


def _images(P, Q, w):
    """{w p + (1 - w) Π_Q(p) : p ∈ P} as a list of closed float intervals.

    Each interval of P is split at Q's interval ends and hole centres; on
    each open piece Π_Q is either the identity or one constant endpoint,
    and at the split points every nearest point is taken. The geometry is
    exact (Fractions); only the images are rounded.
    """
    P = [(F(lo), F(hi)) for lo, hi in P]
    Q = [(F(lo), F(hi)) for lo, hi in Q]
    ends = [x for iv in Q for x in iv]
    centres = [(Q[k][1] + Q[k + 1][0]) / 2 for k in range(len(Q) - 1)]
    splits = sorted(set(ends + centres))

    def image(x, p):
        return w * float(x) + (1 - w) * float(p)

    out = []
    for lo, hi in P:
        cuts = [lo] + [s for s in splits if lo < s < hi] + [hi]
        for x in cuts:
            out += [(image(x, p),) * 2 for p in _nearest_points(x, Q)]
        for a, b in zip(cuts[:-1], cuts[1:]):
            if a == b:
                continue
            (p,) = _nearest_points((a + b) / 2, Q)
            if p == (a + b) / 2:  # inside Q: Π_Q is the identity
                out.append((float(a), float(b)))
            else:
                out.append((image(a, p), image(b, p)))
    return out


def brute_metric_average(A, B, t):
    a, b = [tuple(iv) for iv in A.intervals], [tuple(iv) for iv in B.intervals]
    return IntervalSet(_images(a, b, t) + _images(b, a, 1 - t))


def brute_intersection(A, B):
    out = []
    for al, ar in A.intervals:
        for bl, br in B.intervals:
            lo, hi = max(al, bl), min(ar, br)
            if lo <= hi:
                out.append((lo, hi))
    return out


def is_subset(pairs, Y, tol):
    """Every interval in ``pairs`` lies inside one interval of Y (gaps <= tol closed)."""
    iv = Y.intervals
    for lo, hi in pairs:
        k = np.searchsorted(iv[:, 0], lo + tol, side="right") - 1
        if k < 0:
            return False
        reach = iv[k, 1]
        while reach < hi - tol and k + 1 < len(iv) and iv[k + 1, 0] <= reach + tol:
            k += 1
            reach = iv[k, 1]
        if reach < hi - tol:
            return False
    return True


def scale(*sets):
    return max(max(abs(s.left[0]), abs(s.right[-1])) for s in sets) + 1.0


# --- strategies --------------------------------------------------------------

coordinates = st.one_of(
    st.integers(-200, 200).map(lambda k: k / 4),  # dyadic: exact ties happen
    st.floats(-50, 50, allow_nan=False, allow_infinity=False, allow_subnormal=False),
)
lengths = st.one_of(
    st.just(0.0),  # point intervals
    st.integers(0, 12).map(lambda k: k / 4),
    st.floats(0, 8, allow_nan=False, allow_infinity=False, allow_subnormal=False),
)


@st.composite
def interval_sets(draw, max_size=50):
    n = draw(st.integers(1, max_size))
    pairs = [(lo, lo + draw(lengths)) for lo in draw(st.lists(coordinates, min_size=n, max_size=n))]
    return IntervalSet(pairs)


@st.composite
def pairs_of_sets(draw):
    A = draw(interval_sets())
    B = A if draw(st.integers(0, 9)) == 0 else draw(interval_sets())
    return A, B


weights = st.one_of(
    st.sampled_from([0.25, 0.5, 0.75]),
    st.floats(0.01, 0.99, allow_nan=False),
)


# --- construction ------------------------------------------------------------


def test_construction_sorts_and_merges():
    A = IntervalSet([(5, 6), (0, 1), (1, 2), (2.5, 2.5), (5.5, 7)])
    np.testing.assert_array_equal(A.intervals, [[0, 2], [2.5, 2.5], [5, 7]])
    assert A.intervals.dtype == np.float64
    assert not A.intervals.flags.writeable
    assert len(A) == 3
    assert A.measure() == 4.0
    np.testing.assert_array_equal(A.holes(), [[2, 2.5], [2.5, 5]])
    assert A.convex_hull() == IntervalSet([(0, 7)])
    np.testing.assert_array_equal(A.contains([-1, 0, 1.5, 2.25, 2.5, 7, 7.1]),
                                  [False, True, True, False, True, True, False])
    assert A.contains(2.5) is True
    np.testing.assert_allclose(A.distance([-1, 2.2, 3, 8]), [1, 0.2, 0.5, 1])


@pytest.mark.parametrize(
    "pairs, message",
    [
        ([], "no interval given"),
        ([(0, float("nan"))], r"interval 0 is \(0.0, nan\): endpoints must be finite"),
        ([(0, 1), (float("-inf"), 2)], r"interval 1 is \(-inf, 2.0\)"),
        ([(0, 1), (3, 2)], r"interval 1 is \(3.0, 2.0\): left > right"),
        ([1, 2, 3], r"pairs, got an array of shape \(3,\)"),
        ([("a", 1)], "cannot read the intervals as numbers"),
    ],
)
def test_bad_construction_names_the_value(pairs, message):
    with pytest.raises(ValueError, match=message):
        IntervalSet(pairs)


def test_equals_with_tolerance_sees_small_holes():
    A = IntervalSet([(0, 1), (2, 3)])
    assert A.equals(IntervalSet([(0, 1 + 1e-12), (2, 3)]), tol=1e-9)
    assert not A.equals(IntervalSet([(0, 1 + 1e-12), (2, 3)]))
    assert not A.equals(IntervalSet([(0, 3)]), tol=1e-9)
    assert IntervalSet([(0, 1), (1 + 1e-12, 2)]).equals(IntervalSet([(0, 2)]), tol=1e-9)
    with pytest.raises(ValueError, match="tol must be finite and >= 0"):
        A.equals(A, tol=-1)


# --- Example 8 of the paper --------------------------------------------------

EX8_A = IntervalSet([(0, 1), (5, 6), (7.5, 8), (9, 10), (11.5, 14)])
EX8_B = IntervalSet([(1, 4), (5, 6.5), (14, 16)])


@pytest.mark.parametrize("t", [0.25, 0.5, 0.75])
def test_example_8_closed_form(t):
    s = 1 - t
    # The paper's closed form with X = [-2, 20]: C_t = X \ (union of holes).
    holes = [
        (t * -2 + s * -2, t * 0 + s * 1),
        (t * 1 + s * 3, t * 5 + s * 3),
        (t * 5 + s * 4, t * 5 + s * 5),
        (t * 6 + s * 6.5, t * 7.5 + s * 6.5),
        (t * 8 + s * 6.5, t * 9 + s * 6.5),
        (t * 10 + s * 6.5, t * 11.5 + s * 14),
        (t * 14 + s * 16, t * 20 + s * 20),
    ]
    expected = [(holes[k][1], holes[k + 1][0]) for k in range(len(holes) - 1)]
    C = metric_average(EX8_A, EX8_B, t)
    np.testing.assert_allclose(C.intervals, expected, rtol=0, atol=1e-12)
    assert C.equals(brute_metric_average(EX8_A, EX8_B, t), tol=1e-12)


def test_example_8_cancellation_recovers_both_operands():
    for t in (0.25, 0.5, 0.75):
        C = metric_average(EX8_A, EX8_B, t)
        assert cancel(C, EX8_B, t).equals(EX8_A, tol=1e-12)
        assert cancel(C, EX8_A, 1 - t).equals(EX8_B, tol=1e-12)


# --- properties (hypothesis) ---------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(pairs_of_sets(), weights)
def test_fast_algorithm_agrees_with_definition_1(sets, t):
    A, B = sets
    assert metric_average(A, B, t).equals(brute_metric_average(A, B, t), tol=RTOL * scale(A, B))


@settings(deadline=None)
@given(pairs_of_sets(), weights)
def test_end_weights_and_symmetry(sets, t):
    A, B = sets
    assert metric_average(A, B, 0) is B
    assert metric_average(A, B, 1) is A
    assert metric_average(A, B, t).equals(metric_average(B, A, 1 - t), tol=RTOL * scale(A, B))


@settings(deadline=None)
@given(interval_sets(), weights)
def test_average_with_itself_is_itself(A, t):
    assert metric_average(A, IntervalSet(A.intervals), t).equals(A, tol=RTOL * scale(A))


@settings(deadline=None)
@given(pairs_of_sets(), weights)
def test_between_intersection_and_minkowski_average(sets, t):
    A, B = sets
    C = metric_average(A, B, t)
    tol = RTOL * scale(A, B)
    assert is_subset(brute_intersection(A, B), C, tol)
    assert is_subset([tuple(iv) for iv in C.intervals], minkowski_average(A, B, t), tol)


@settings(deadline=None)
@given(pairs_of_sets(), weights, weights)
def test_metric_property(sets, t, s):
    A, B = sets
    lhs = hausdorff(metric_average(A, B, t), metric_average(A, B, s))
    assert lhs == pytest.approx(abs(t - s) * hausdorff(A, B), rel=RTOL, abs=RTOL * scale(A, B))


@settings(deadline=None)
@given(pairs_of_sets(), weights)
def test_measure_is_linear_in_the_weight(sets, t):
    A, B = sets
    expected = t * A.measure() + (1 - t) * B.measure()
    got = metric_average(A, B, t).measure()
    assert got == pytest.approx(expected, rel=RTOL, abs=RTOL * scale(A, B) * (len(A) + len(B)))


@settings(deadline=None)
@given(pairs_of_sets(), weights)
def test_hole_count_is_subadditive(sets, t):
    A, B = sets
    assert len(metric_average(A, B, t).holes()) <= len(A.holes()) + len(B.holes())


@settings(max_examples=300, deadline=None)
@given(pairs_of_sets(), weights)
def test_cancellation(sets, t):
    A, B = sets
    C = metric_average(A, B, t)
    tol = RTOL * scale(A, B, C) / min(t, 1 - t)
    assert cancel(C, B, t).equals(A, tol=tol)
    assert cancel(C, A, 1 - t).equals(B, tol=tol)


@settings(deadline=None)
@given(pairs_of_sets())
def test_hausdorff_against_dense_sampling(sets):
    A, B = sets
    # Sample both sets densely, including the hole centres where sup dist sits.
    def samples(X, Y):
        pts = [np.linspace(lo, hi, 33) for lo, hi in X.intervals]
        centres = Y.holes().mean(axis=1) if len(Y) > 1 else np.empty(0)
        return np.concatenate(pts + [centres[X.contains(centres)]])

    expected = max(B.distance(samples(A, B)).max(), A.distance(samples(B, A)).max())
    assert hausdorff(A, B) == pytest.approx(expected, rel=RTOL, abs=RTOL * scale(A, B))


# --- errors ------------------------------------------------------------------


@pytest.mark.parametrize("t", [-0.1, 1.5, float("nan")])
def test_weight_outside_unit_interval(t):
    with pytest.raises(ValueError, match=r"weight t must lie in \[0, 1\]"):
        metric_average(EX8_A, EX8_B, t)


@pytest.mark.parametrize("t", [0.0, 1.0, 2.0])
def test_cancel_needs_open_weight(t):
    with pytest.raises(ValueError, match=r"open interval \(0, 1\)"):
        cancel(EX8_A, EX8_B, t)


def test_cancel_rejects_a_set_that_is_no_average():
    # μ(A ⊕_t B) = t μ(A) + (1 - t) μ(B) >= (1 - t) μ(B), so no A gives this C.
    B = IntervalSet([(0, 10)])
    C = IntervalSet([(0, 1)])
    with pytest.raises(ValueError, match="is not the metric average of B"):
        cancel(C, B, 0.5)


def test_minkowski_average_fills_holes():
    A = IntervalSet([(0, 1), (3, 4)])
    M = minkowski_average(A, A, 0.5)
    np.testing.assert_array_equal(M.intervals, [[0, 1], [1.5, 2.5], [3, 4]])
    assert metric_average(A, A, 0.5) == A


def test_blockwise_classification_equals_the_whole():
    # Large sets are classified block by block (each block against its
    # window of the other set); small blocks here exercise every seam.
    from reconstruct.intervals import _classify, _classify_blocks, _extended_holes, _extension

    rng = np.random.default_rng(5)
    def random(n):
        ends = np.cumsum(rng.exponential(1.0, 2 * n) * (rng.random(2 * n) < 0.9)).reshape(n, 2)
        return IntervalSet(np.round(ends * 4) / 4)  # dyadic: ties happen
    A, B = random(3000), random(2000)
    x_min, x_max = _extension(np.concatenate([A.intervals.ravel(), B.intervals.ravel()]))
    b_ext = np.concatenate([[[x_min, x_min]], B.intervals, [[x_max, x_max]]])
    lo, hi = _extended_holes(A.intervals, x_min, x_max)
    whole = _classify(lo, hi, b_ext)
    for block in (1, 7, 64):
        parts = _classify_blocks(lo, hi, b_ext, block=block)
        np.testing.assert_array_equal(parts[0], whole[0])
        np.testing.assert_array_equal(parts[1], whole[1])
    # and the whole average of sets this large still cancels exactly
    C = metric_average(A, B, 0.375)
    assert cancel(C, B, 0.375).equals(A, tol=1e-9 * scale(A, B) / 0.375)


def test_blockwise_locate_equals_searchsorted():
    from reconstruct.intervals import _locate

    rng = np.random.default_rng(9)
    edges = np.sort(np.round(rng.uniform(0, 100, 5000) * 4) / 4)
    queries = np.sort(np.round(rng.uniform(-5, 105, 7000) * 4) / 4)
    for block in (1, 13, 1 << 14):
        np.testing.assert_array_equal(_locate(edges, queries, block=block),
                                      np.searchsorted(edges, queries, side="right"))
