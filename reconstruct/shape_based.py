"""Signed-distance ("shape-based") interpolation, the usual method, for comparison.

Between two neighbouring sections the signed distances are interpolated
linearly in z and the zero level is the interpolated section (Raya and
Udupa's shape-based interpolation). It is what most tools do; it blends
shapes rather than moving them, so a section that moves sideways fades out
in one place and in at the other.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .section import Section
from .volume import signed_distance

if TYPE_CHECKING:
    from .stack import SliceStack

__all__ = ["refine_sdf"]


def refine_sdf(stack: SliceStack, levels: int) -> SliceStack:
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

    def run(z, sections):
        z_out, s_out = [], []
        for i in range(len(z)):
            z_out.append(float(z[i]))
            s_out.append(sections[i])
            if i + 1 == len(z):
                break
            a, b = sections[i], sections[i + 1]
            da, db = signed_distance(a), signed_distance(b)
            for k in range(1, steps):
                lam = k / steps  # weight of the upper section
                z_out.append(float((1 - lam) * z[i] + lam * z[i + 1]))
                s_out.append(Section((1 - lam) * da + lam * db <= 0, a.grid))
        return z_out, s_out

    return stack.map_runs(run)
