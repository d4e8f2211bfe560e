"""Every numerical tolerance of the package, in one place.

Each constant says what it is relative to. The 2D ones are in pixels of the
grid at hand and are explained where they are used, in ``section``.
"""

#: Relative tolerance (times the largest coordinate magnitude) under which
#: two 1D results are taken as equal, e.g. when ``cancel`` checks its answer.
INTERVAL_RTOL = 1e-9

#: Relative size (times the coordinate magnitude) of floating-point rounding
#: in 1D set arithmetic: holes narrower than this, or overlapping by less,
#: come from rounding and are not structure.
ROUNDING_RTOL = 64 * 2.220446049250313e-16
