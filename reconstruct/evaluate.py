"""How good is a reconstruction: leave-one-out, the truth, convergence."""

import math
import time

import numpy as np

from ._tolerances import Z_MATCH
from .average import hausdorff
from .errors import InputError
from .pipeline import refine
from .rows import ROW_SCHEMES
from .section import Section
from .stack import SliceStack
from .subdivision import scheme_degree

__all__ = ["leave_one_out", "truth_sections", "mesh_to_truth", "convergence", "dice"]


def dice(a, b):
    """Dice coefficient 2|A ∩ B| / (|A| + |B|) of two Sections (1 when both are empty)."""
    na, nb = np.count_nonzero(a.mask), np.count_nonzero(b.mask)
    if na + nb == 0:
        return 1.0
    return 2.0 * np.count_nonzero(a.mask & b.mask) / (na + nb)


def _support(scheme):
    if scheme == "sdf":
        return 1
    if scheme in ROW_SCHEMES:
        return 3  # the cubics that locate a PCT need four sections
    return scheme_degree(scheme) + 1


def leave_one_out(stack, *, scheme="chaikin", levels=3, max_sections=8):
    """Drop each interior section, reconstruct from the others, compare at its z.

    Only the sections within the scheme's support (m + 1 on each side of
    the dropped one) are refined: farther ones do not reach its z. When a
    stack has more interior sections than ``max_sections``, an evenly spaced
    sample of them is dropped, and the result says so.

    Returns
    -------
    dict
        ``per_section``: ``[{"index", "z", "hausdorff", "dice", "empty"}]``
        (an empty reconstruction is infinitely far: null in JSON), ``max``,
        ``mean``, ``mean_dice``, ``sampled`` (bool), ``interior`` (how many
        could be dropped) and ``seconds``.
    """
    started = time.perf_counter()
    w = _support(scheme)
    runs = stack.runs()
    candidates = [i for a, b in runs for i in range(a + 1, b - 1)]
    chosen = candidates
    if len(candidates) > max_sections:
        chosen = sorted({candidates[int(round(k))] for k in np.linspace(0, len(candidates) - 1, max_sections)})
    rows = []
    for i in chosen:
        a, b = next((a, b) for a, b in runs if a <= i < b)
        lo, hi = max(a, i - w), min(b, i + w + 1)
        keep = [k for k in range(lo, hi) if k != i]
        sub = SliceStack(stack.z[keep], [stack.sections[k] for k in keep])
        F = refine(sub, scheme, levels).at(stack.z[i])
        S = stack.sections[i]
        empty = F is None or F.is_empty  # e.g. signed distances of sections that do not overlap
        rows.append({"index": i, "z": float(stack.z[i]), "hausdorff": math.inf if empty else float(hausdorff(F, S)),
                     "dice": 0.0 if empty else float(dice(F, S)), "empty": bool(empty)})
    h = [r["hausdorff"] for r in rows]
    return {"per_section": rows, "max": max(h) if h else None, "mean": float(np.mean(h)) if h else None,
            "mean_dice": float(np.mean([r["dice"] for r in rows])) if rows else None,
            "sampled": len(chosen) < len(candidates), "interior": len(candidates),
            "seconds": time.perf_counter() - started}


def truth_sections(refined, shape, spacing, reference_stack=None):
    """Hausdorff distance between the true and the reconstructed section at
    every refined z, and at the shape's reference heights (e.g. the survey's
    four sections, by the metric interpolant).

    Returns
    -------
    dict
        ``per_z``, ``max``, ``max_interior`` (over ``shape.interior(spacing)``),
        ``interior``, ``reference`` (``[{"z", "hausdorff"}]``) and ``reference_max``.
    """
    grid = refined.grid
    lo, hi = shape.interior(spacing)
    rows = []
    for z, F in refined:
        if not (shape.z_range[0] <= z <= shape.z_range[1]):
            continue
        T = Section.from_geometry(shape.section(z), grid)
        if (F is None or F.is_empty) and T.is_empty:
            continue
        rows.append({"z": float(z), "hausdorff": float(hausdorff(F, T)) if not (F is None or F.is_empty) else math.inf})
    ref = []
    for z in shape.reference_z(spacing):
        if refined.z[0] <= z <= refined.z[-1]:
            ref.append({"z": float(z), "hausdorff": float(hausdorff(refined.at(z),
                                                                   Section.from_geometry(shape.section(z), grid)))})
    inner = [r["hausdorff"] for r in rows if lo - Z_MATCH <= r["z"] <= hi + Z_MATCH]
    return {"per_z": rows, "max": max(r["hausdorff"] for r in rows),
            "max_interior": max(inner) if inner else None, "interior": [lo, hi],
            "reference": ref, "reference_max": max((r["hausdorff"] for r in ref), default=None)}


def mesh_to_truth(mesh, shape, spacing, *, samples=60_000):
    """Two-sided mesh-to-surface distances, over the whole object and its interior."""
    from .surface import surface_distance

    lo, hi = shape.interior(spacing)
    whole = surface_distance(mesh, shape.sdf, shape.box3d(), samples=samples)
    inner = surface_distance(mesh, shape.sdf, shape.box3d(), samples=samples,
                             keep=lambda p: (p[:, 2] >= lo) & (p[:, 2] <= hi))
    return {"whole": whole, "interior": inner, "interior_range": [lo, hi]}


def convergence(shape, spacings, *, scheme="chaikin", levels=3, pixel_size=0.005):
    """Errors of the reconstruction as the slice spacing shrinks.

    For every spacing the shape is sampled, refined and compared with the
    truth at every refined z in the shape's interior; the observed order
    between consecutive spacings is log(e1 / e2) / log(h1 / h2).

    Returns
    -------
    dict
        ``rows``: ``[{"spacing", "max", "mean", "order"}]`` and ``fit_order``
        (least squares slope of log max error against log spacing).
    """
    grid = shape.grid(pixel_size)
    rows = []
    for h in spacings:
        stack = shape.stack(h, grid=grid)
        refined = refine(stack, scheme, levels)
        lo, hi = shape.interior(h)
        errs = [float(hausdorff(F, Section.from_geometry(shape.section(z), grid)))
                for z, F in refined if lo <= z <= hi and not (F is None or F.is_empty)]
        if not errs:
            raise InputError(f"convergence: at spacing {h:g} no reconstructed section lies in the interior "
                             f"[{lo:g}, {hi:g}] of {shape.name}; use smaller spacings")
        rows.append({"spacing": float(h), "max": max(errs), "mean": float(np.mean(errs))})
    rows[0]["order"] = None
    for a, b in zip(rows, rows[1:]):
        ok = a["max"] > 0 and b["max"] > 0 and a["spacing"] != b["spacing"]
        b["order"] = math.log(a["max"] / b["max"]) / math.log(a["spacing"] / b["spacing"]) if ok else None
    usable = [r for r in rows if r["max"] > 0]
    fit = None
    if len(usable) > 1:
        fit = float(np.polyfit(np.log([r["spacing"] for r in usable]), np.log([r["max"] for r in usable]), 1)[0])
    return {"shape": shape.name, "scheme": scheme, "levels": levels, "pixel_size": pixel_size,
            "rows": rows, "fit_order": fit}
