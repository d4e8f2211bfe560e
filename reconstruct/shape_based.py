"""Signed-distance ("shape-based") interpolation, the usual method, for comparison.

Between two neighbouring sections the signed distances are interpolated
linearly in z and the zero level is the interpolated section (Raya and
Udupa's shape-based interpolation). It is what most tools do; it blends
shapes rather than moving them, so a section that moves sideways fades out
in one place and in at the other.
"""

from .section import Section
from .stack import SliceStack
from .volume import signed_distance

__all__ = ["refine_sdf"]


def refine_sdf(stack, levels):
    """The stack at the linear scheme's refined z, by signed-distance interpolation.

    Parameters
    ----------
    stack : SliceStack
        Of Sections.
    levels : int
        ``2**levels`` sections per input interval, as the linear scheme.

    Returns
    -------
    SliceStack
        Every run refined on its own; empty sections kept.
    """
    steps = 2 ** int(levels)
    z_out, s_out = [], []
    previous = 0
    for start, stop in stack.runs():
        z_out += stack.z[previous:start].tolist()
        s_out += list(stack.sections[previous:start])
        for i in range(start, stop):
            z_out.append(float(stack.z[i]))
            s_out.append(stack.sections[i])
            if i + 1 == stop:
                break
            a, b = stack.sections[i], stack.sections[i + 1]
            da, db = signed_distance(a), signed_distance(b)
            for k in range(1, steps):
                lam = k / steps  # weight of the upper section
                z_out.append(float((1 - lam) * stack.z[i] + lam * stack.z[i + 1]))
                s_out.append(Section._wrap((1 - lam) * da + lam * db <= 0, a.grid))
        previous = stop
    z_out += stack.z[previous:].tolist()
    s_out += list(stack.sections[previous:])
    return SliceStack(z_out, s_out)
