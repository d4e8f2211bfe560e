"""Where each kind of set registers its kernels of averages and distances.

``reconstruct.average`` validates and dispatches here on the type of the
first operand; each set type registers its own kernels beside its
definition (numbers and points in ``average``, IntervalSet in
``intervals``, Section in ``section``), so no module needs another's
internals.
"""

import functools
import numbers

import numpy as np

from .errors import InputError


def kind_of(x):
    """The kind of a set, as named in messages: ``"number"``, ``"point"``
    or the type's name."""
    if isinstance(x, numbers.Real):
        return "number"
    if isinstance(x, np.ndarray):
        return "point"
    return type(x).__name__


def check_same_kind(A, B, name):
    """Refuse operands of different kinds, or of one kind that cannot be
    combined (Sections on different grids)."""
    ka, kb = kind_of(A), kind_of(B)
    if ka != kb:
        raise InputError(f"{name}: operands must be of the same kind, got {ka} and {kb}")
    compatible(A, B, name)


def _unsupported(name):
    def kernel(A, *args):
        raise TypeError(f"{name}: unsupported set type {type(A).__name__}")
    return kernel


#: ``compatible(A, B, name)`` raises if two sets of one kind cannot be combined.
compatible = functools.singledispatch(lambda A, B, name: None)
#: ``metric(A, B, t)``, ``minkowski(A, B, t)``: the averages, weight checked.
metric = functools.singledispatch(_unsupported("metric_average"))
minkowski = functools.singledispatch(_unsupported("minkowski_average"))
#: ``hausdorff(A, B)``, ``directed(A, B)``: the distances.
hausdorff = functools.singledispatch(_unsupported("hausdorff"))
directed = functools.singledispatch(_unsupported("directed_hausdorff"))


@functools.singledispatch
def linked(A, B, t, link_distance):
    """``linked(A, B, t, link_distance)``: the metric average part by part
    (``_links``); a kind without parts has the plain metric average."""
    return metric(A, B, t)


#: Set type -> ``step(sets, m, workers, link_distance)``: one step of the
#: degree-m spline scheme by metric averages (part by part, unless
#: ``link_distance`` is None), for a kind that runs it as one batch (see
#: ``average.spline_step``); the other kinds average pair by pair.
metric_spline_steps = {}
