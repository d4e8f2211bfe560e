"""Error reports: a JSON a program can parse and one HTML page a person can read.

The page is self-contained (images embedded as data URIs, styles inline) and
opens offline. Pictures: error against z with the input z marked, input
sections overlaid with the reconstruction's contours, the mesh rendered off
screen (coloured by the distance to the truth when it is known), and for a
convergence study a log-log plot.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from typing import TYPE_CHECKING

import numpy as np

from ._tolerances import SPECK_PIXELS
from .records import Evaluation, TruthFigures

if TYPE_CHECKING:
    from concurrent.futures import Executor

    import trimesh

    from .analytic import Shape
    from .pipeline import Reconstruction
    from .records import Convergence, ReportDocument
    from .stack import SliceStack

__all__ = ["evaluate_reconstruction", "report_bytes", "html_report", "pictures", "convergence_plot",
           "convergence_png"]


def _png(fig):
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def evaluate_reconstruction(input_stack: SliceStack, result: Reconstruction, *, scheme: str, levels: int,
                            truth: Shape | None = None, spacing: float | None = None, loo: bool = True,
                            max_loo: int = 8, mesh_samples: int = 60_000, jobs: int | Executor | None = None
                            ) -> Evaluation:
    """Every figure of the report for one reconstructed structure.

    Parameters
    ----------
    input_stack : SliceStack
    result : Reconstruction
    scheme, levels
        As reconstructed (leave-one-out repeats them).
    truth : analytic shape, optional
        When known: sections and mesh are compared with it.
    spacing : float, optional
        The slice spacing (for the shape's interior range).
    loo : bool, optional
        Measure leave-one-out.
    max_loo : int, optional
        Interior sections dropped at most.
    mesh_samples : int, optional
        Points per side of the mesh-to-truth distances.
    jobs : int, Workers or concurrent.futures.Executor, optional
        Where the dropped sections' reconstructions run (see
        :func:`reconstruct.evaluate.leave_one_out`).

    Returns
    -------
    Evaluation
        The pipeline's report, leave-one-out, the truth and the time the
        evaluation took.
    """
    import time

    from . import evaluate
    from .average import metric_average
    from .pipeline import scheme_average

    distance = result.report.settings.link_distance
    average = metric_average if distance is None else scheme_average(None, distance)
    t0 = time.perf_counter()
    loo = evaluate.leave_one_out(input_stack, scheme=scheme, levels=levels, max_sections=max_loo,
                                 average=average, ends=result.report.settings.ends, jobs=jobs) if loo else None
    figures = None
    if truth is not None:
        spacing = spacing or float(np.min(np.diff(input_stack.z)))
        figures = TruthFigures(truth.name, spacing, evaluate.truth_sections(result.stack, truth, spacing),
                               evaluate.mesh_to_truth(result.mesh, truth, spacing, samples=mesh_samples))
    return Evaluation(result.report, loo, figures, time.perf_counter() - t0)


# --- pictures -------------------------------------------------------------------------


def error_plot(name, input_stack, ev):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    _points(ax, ev.reconstruction.input_fidelity.per_section, "s", ms=5, color="tab:gray",
            label="input vs mesh section")
    if _has_loo(ev):
        _points(ax, ev.leave_one_out.per_section, "o", color="tab:orange", label="leave-one-out")
    if ev.truth:
        _points(ax, [r for r in ev.truth.sections.per_z if math.isfinite(r.hausdorff)], "-", color="tab:blue",
                label="refined section vs truth")
        lo, hi = ev.truth.sections.interior
        ax.axvspan(lo, hi, color="tab:blue", alpha=0.06, label="interior range")
    for z in input_stack.z:
        ax.axvline(z, color="k", lw=0.4, alpha=0.35)
    ax.set_xlabel("z  (thin lines: input sections)")
    ax.set_ylabel("Hausdorff distance")
    ax.set_title(f"{name}: error against z")
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    return _png(fig)


def _points(ax, rows, style, **kw):
    ax.plot([r.z for r in rows], [r.hausdorff for r in rows], style, **kw)


def _has_loo(ev):
    return bool(ev.leave_one_out and ev.leave_one_out.per_section)


def overlay_plot(name, input_stack, mesh, count=4):
    from .mesh import mesh_sections

    plt = _plt()
    idx = [i for i, s in enumerate(input_stack.sections) if s is not None and not s.is_empty]
    pick = [idx[int(round(k))] for k in np.linspace(0, len(idx) - 1, min(count, len(idx)))]
    fig, axes = plt.subplots(1, len(pick), figsize=(3.4 * len(pick), 3.4), squeeze=False)
    g = input_stack.grid
    extent = (g.bounds[0], g.bounds[2], g.bounds[1], g.bounds[3])
    cuts = mesh_sections(mesh, [input_stack.z[i] for i in pick])  # one sort of the faces for every plane
    for ax, i, geom in zip(axes[0], pick, cuts):
        S = input_stack.sections[i]
        ax.imshow(S.mask, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=2.5, interpolation="nearest")
        for poly in getattr(geom, "geoms", [geom]):
            if poly.is_empty:
                continue
            for ring in [poly.exterior, *poly.interiors]:
                x, y = ring.xy
                ax.plot(x, y, color="tab:red", lw=1.0)
        ax.set_title(f"z = {input_stack.z[i]:.4g}", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_aspect("equal")
    fig.suptitle(f"{name}: input sections (grey) and the mesh's cross-sections (red)", fontsize=10)
    return _png(fig)


def mesh_render(mesh, truth=None):
    import pyvista as pv

    pv.OFF_SCREEN = True
    try:
        import vtk

        vtk.vtkObject.GlobalWarningDisplayOff()
    except ImportError:  # pragma: no cover
        pass
    poly = pv.wrap(mesh)
    plotter = pv.Plotter(off_screen=True, window_size=(760, 560))
    bar = {"vertical": True, "position_x": 0.86, "position_y": 0.15, "height": 0.7, "width": 0.05,
           "title_font_size": 14, "label_font_size": 12, "fmt": "%.3g"}
    if truth is not None:
        distance = np.abs(truth.sdf(np.asarray(mesh.vertices)))
        top = float(np.percentile(distance, 99.5)) or 1.0
        plotter.add_mesh(poly, scalars=distance, cmap="turbo", clim=(0, top), smooth_shading=True,
                         scalar_bar_args={"title": "distance to\nthe truth", **bar})
    else:
        plotter.add_mesh(poly, color="#d8c69a", smooth_shading=True)
    plotter.set_background("white")
    plotter.view_isometric()
    plotter.reset_camera()  # frames the bounding sphere: the whole object, whatever its shape
    img = plotter.screenshot(return_img=True)
    plotter.close()
    plt = _plt()
    fig = plt.figure(figsize=(img.shape[1] / 90, img.shape[0] / 90))
    fig.figimage(img)
    return _png(fig)


def loo_plot(name, ev):
    plt = _plt()
    rows = ev.leave_one_out.per_section
    fig, ax = plt.subplots(figsize=(7.5, 3.0))
    ax.bar([str(r.index) for r in rows], [r.hausdorff for r in rows], color="tab:orange")
    ax.set_xlabel("dropped input section (index)")
    ax.set_ylabel("Hausdorff distance")
    ax.set_title(f"{name}: leave-one-out error")
    return _png(fig)


def convergence_plot(study: Convergence) -> str:
    """The log-log plot of a convergence study: max and mean error by
    spacing, an order-1 line and one pixel.

    Parameters
    ----------
    study : Convergence

    Returns
    -------
    str
        The PNG as a data URI.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    h = [r.spacing for r in study.rows]
    ax.loglog(h, [r.max for r in study.rows], "o-", label="max")
    ax.loglog(h, [r.mean for r in study.rows], "s--", label="mean")
    ref = study.rows[0].max * (np.array(h) / h[0])
    ax.loglog(h, ref, ":", color="gray", label="order 1")
    ax.axhline(study.pixel_size, color="tab:red", linewidth=0.8, label="one pixel")
    ax.set_xlabel("slice spacing h")
    ax.set_ylabel("Hausdorff distance to the truth")
    fit = "undefined" if study.fit_order is None else f"{study.fit_order:.2f}"
    title = f"{study.shape}, {study.scheme}: fitted order {fit}"
    if study.within_a_pixel:
        title += "\nevery max within one pixel: a finer pixel shows the order"
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    return _png(fig)


def convergence_png(study: Convergence) -> bytes:
    """The convergence plot as PNG bytes.

    Parameters
    ----------
    study : Convergence

    Returns
    -------
    bytes
    """
    return base64.b64decode(convergence_plot(study).split(",", 1)[1])


# --- the page ----------------------------------------------------------------------------

_STYLE = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;
color:#222;line-height:1.45}h1{font-size:1.6em}h2{margin-top:1.6em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}
th{background:#f4f4f4}td:first-child,th:first-child{text-align:left}img{max-width:100%;display:block;margin:.6em 0}
.note{color:#555;font-size:.92em}.bad{color:#b00}.good{color:#070}code{background:#f4f4f4;padding:0 .2em}
"""

_CHECK = """
window.addEventListener('load',function(){var im=document.images,ok=0;
for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0)ok++;}
document.body.setAttribute('data-images-loaded',ok+'/'+im.length);});
"""


def _table(rows, head):
    out = ["<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"]
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in r) + "</tr>")
    return "".join(out) + "</table>"


def _fmt(v):
    if v is None:
        return "-"
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:.4g}"
    return str(v)


#: Components listed one by one in a report; the rest are counted by genus.
_LARGEST = 5


def _schemes_text(doc):
    """``scheme <b>chaikin</b>``, or every scheme a comparison ran."""
    names = [str(doc.settings.scheme)]
    if doc.comparison:
        names = list(dict.fromkeys(r.scheme.rsplit(" / ", 1)[-1] for r in doc.comparison))
    return ("schemes " if len(names) > 1 else "scheme ") + ", ".join(f"<b>{html.escape(n)}</b>" for n in names)


def _pixel_text(inp):
    sizes = inp.pixel_sizes or ({"": inp.pixel_size} if inp.pixel_size else {})
    if not sizes:
        return ""
    each = (f"{next(iter(sizes.values())):g}" if len(set(sizes.values())) == 1
            else ", ".join(f"{html.escape(n)} {v:g}" for n, v in sizes.items()))
    return f", pixel size {each}" + (" (from the data's point spacing and extent)" if inp.pixel_size_default else "")


def _structure_html(name, ev, images):
    rec = ev.reconstruction
    timings = {**rec.timings, "evaluation": ev.evaluation_seconds}
    levels = rec.settings.levels
    from .stack import DEFAULT_LEVELS_RULE

    chosen = f" (from the data: {DEFAULT_LEVELS_RULE})" if rec.settings.levels_from_data else ""
    parts = [f"<h2>{html.escape(name)}</h2>", f"<p>{levels} refinement levels{chosen}</p>", _mesh_table(rec.mesh),
             _cavalieri_html(ev.cavalieri_volume, rec.ends.volume),
             _table([[k, v] for k, v in timings.items()], ["stage", "seconds"]), _ends_html(rec.ends),
             _fidelity_html(rec.input_fidelity)]
    if _has_loo(ev):
        parts.append(_loo_html(ev.leave_one_out, images["loo"]))
    if ev.truth:
        parts.append(_truth_html(ev.truth))
    parts.append(f'<img alt="error against z" src="{images["error"]}">')
    parts.append(f'<img alt="input sections and reconstructed contours" src="{images["overlay"]}">')
    parts.append(f'<img alt="mesh rendering" src="{images["render"]}">')
    return "".join(parts)


def _mesh_table(m):
    largest = m.per_component[:_LARGEST]
    return _table([
        ["faces", m.faces], ["vertices", m.vertices], ["watertight", m.watertight],
        ["volume", m.volume], ["surface area", m.area], ["components", m.components],
        ["components by genus", m.genus_counts()],
        [f"largest {len(largest)} (volume, genus, Euler characteristic)",
         "; ".join(f"{c.volume:.4g}, genus {c.genus}, χ {c.euler}" for c in largest)],
        ["bounding box", " .. ".join(", ".join(f"{v:.4g}" for v in b) for b in m.bounds)],
    ], ["mesh", "value"])


def _cavalieri_html(cavalieri, volumes):
    """The series' own volume of an object beside the mesh's under each end model."""
    if cavalieri is None:
        return ""
    rows = [[f"mesh, ends {m}", v, "-" if v is None or not cavalieri else f"{100 * (v / cavalieri - 1):+.2f} %"]
            for m, v in volumes.items()]
    return ("<h3>Volume against the series' own</h3><p class=note>Cavalieri: the object's traces' areas (less its "
            "holes') times their sections' thicknesses, as Reconstruct reports an object's volume; each section "
            "counts as a slab of its thickness, as the <em>half</em> end model makes the ends.</p>"
            + _table([["Cavalieri (traces x thickness)", cavalieri, ""], *rows], ["volume", "value", "against it"]))


#: End caps listed one by one in a report (the largest parts); the rest are counted.
_LARGEST_ENDS = 20


def _ends_html(ends):
    caps = sorted(ends.caps, key=lambda c: -c.area)
    shown = caps[:_LARGEST_ENDS]
    more = (f" The {len(shown)} largest of {len(caps)} parts are listed; the others add "
            f"{sum(c.volume for c in caps[_LARGEST_ENDS:]):.4g} (close)." if len(caps) > len(shown) else "")
    volumes = _table([[m + (" (meshed)" if m == ends.mode else ""), ends.added[m], ends.volume[m]]
                      for m in ends.volume], ["end model", "volume added beyond the end sections", "volume"])
    rows = [[c.run, c.side, c.part, c.z, c.area, c.tip, c.rule, c.volume, c.half_volume]
            for c in shown + ends.inside[:_LARGEST_ENDS]]
    return ("<h3>Ends</h3><p class=note>Where each run of sections ends (docs/ends.md). <em>close</em>: every "
            "part of an end section closes at the tip estimated from its area over its last sections; "
            "<em>half</em>: the end section goes on for half the spacing; <em>flat</em>: it ends at the "
            "section. Under <em>close</em>, a hole or a part that ends between two sections of a run closes "
            "the same way "
            "(its row gives its volume beyond its last section), and a merge or a split gives as its tip the z "
            "where the refined sections part. "
            "Only the meshed model's volume is measured on the mesh; the others are the mesh's "
            f"volume plus the difference of what the models add, from their cap sections.{more}"
            f"{_specks_note(ends.specks)}{_detached_note(ends.detached)}{_debris_html(ends)}</p>"
            + volumes + _table(rows, ["run", "end", "part", "section z", "area", "tip z (close)", "rule",
                                      "added (close)", "added (half)"]))


def _detached_note(detached):
    return (f" {detached} detached bod{'y was' if detached == 1 else 'ies were'} not meshed: no part of "
            f"{'it' if detached == 1 else 'them'} overlaps an input section at or next to its z (what an "
            "approximating scheme makes of a part that ends, dragged towards another body)." if detached else "")


def _debris_html(ends):
    holes, parts = ends.debris_holes, ends.debris_parts
    return (f" Between the input sections, {holes} pixel-scale hole(s) were filled and {parts} fragment(s) "
            "dropped that no input section continues in (what an average leaves where parts split, merge or "
            f"change shape; docs/correspondence.md), changing the volume by {ends.debris_volume:+.4g}."
            if holes or parts else "")


def _specks_note(specks):
    return (f" {specks} speck(s) were not meshed: bodies, or cavities inside the object (filled), holding "
            f"less than {SPECK_PIXELS} pixels over the spacing of the sections, which the grid does not resolve "
            "(a section grazing a thin part's tip, say)." if specks else "")


def _fidelity_html(fid):
    return ("<h3>Fidelity at the input</h3><p class=note>Hausdorff distance between every input section "
            "and the mesh's cross-section at its z. An interpolating scheme (linear, cubic) keeps every input "
            "section; an approximating one (Chaikin, B-splines) keeps the first and last of each run.</p>"
            + _table([[r.z, r.hausdorff] for r in fid.per_section] + [["max", fid.max], ["mean", fid.mean]],
                     ["z", "Hausdorff"]))


def _loo_html(loo, image):
    note = (f"{len(loo.per_section)} of the {loo.interior} interior sections were dropped, evenly "
            "spaced (a sample, to keep the report fast)." if loo.sampled else
            f"Every one of the {loo.interior} interior sections was dropped in turn.")
    parts = ["<h3>Leave-one-out</h3><p class=note>Each interior input section is dropped, the object is "
             f"reconstructed from the others, and the dropped section is compared with the reconstruction "
             f"at its z: how well the method interpolates <em>this</em> data. {note}</p>"]
    if loo.empties:
        parts.append(f"<p class=bad>{loo.empties} of the dropped sections were reconstructed as empty "
                     "(infinitely far): the neighbouring sections do not overlap enough for this scheme.</p>")
    parts.append(_table([[r.index, r.z, r.hausdorff, r.dice] for r in loo.per_section] +
                        [["max", "", loo.max, ""], ["mean", "", loo.mean, loo.mean_dice]],
                        ["section", "z", "Hausdorff", "Dice"]))
    parts.append(f'<img alt="leave-one-out error" src="{image}">')
    return "".join(parts)


def _truth_html(tr):
    s, mt = tr.sections, tr.mesh
    lo, hi = s.interior
    inside = f"z in [{lo:.4g}, {hi:.4g}]"
    rows = [["refined sections vs true sections, max over all z", s.max],
            [f"refined sections vs true sections, max over {inside}", s.max_interior],
            ["mesh to surface, two-sided Hausdorff, whole", mt.whole.hausdorff],
            ["mesh to surface, mean distance, whole", mt.whole.mean],
            [f"mesh to surface, two-sided Hausdorff, {inside}", mt.interior.hausdorff],
            [f"mesh to surface, mean distance, {inside}", mt.interior.mean]]
    if s.reference:
        rows.append(["reference sections (" + ", ".join(f"{r.z:.4g}" for r in s.reference) + "), max",
                     s.reference_max])
    return f"<h3>Against the truth ({html.escape(tr.shape)})</h3>" + _table(rows, ["figure", "value"])


def html_report(doc: ReportDocument, images: dict[str, dict[str, str]], title: str = "reconstruct report") -> str:
    """The self-contained page of a :class:`~reconstruct.records.ReportDocument`.

    Parameters
    ----------
    doc : ReportDocument
    images : dict of str to dict of str to str
        By structure, its pictures as data URIs (:func:`pictures`).
    title : str, optional

    Returns
    -------
    str
        The HTML page.
    """
    s, inp = doc.settings, doc.input
    units = ", units " + html.escape(inp.units) if inp.units else ""
    head = (f"<h1>{html.escape(title)}</h1><p>Input <code>{html.escape(inp.path)}</code> "
            f"({html.escape(inp.kind)}{units}); "
            + _schemes_text(doc) + ", "
            + ("levels from the data (each structure's below)" if s.levels is None else f"{s.levels} levels")
            + _pixel_text(inp)
            + f"; reconstruct {html.escape(doc.version)}.</p>")
    notes = "".join(f"<p class=note>{html.escape(n)}</p>" for n in inp.notes)
    body = "".join(_structure_html(name, ev, images[name]) for name, ev in doc.structures.items())
    if doc.comparison:
        body = _comparison_html(doc.comparison) + body
    return (f"<!doctype html><html lang=en><head><meta charset=utf-8><title>{html.escape(title)}</title>"
            f"<style>{_STYLE}</style></head><body>{head}{notes}{body}<script>{_CHECK}</script></body></html>")


def _comparison_html(rows):
    # inf: an empty reconstruction; blank: nothing to compare with
    cells = [["" if v is None else v for v in (r.scheme, r.seconds, r.loo_max, r.loo_mean, r.truth_max_interior,
                                               r.truth_reference_max, r.mesh_hausdorff_interior,
                                               r.mesh_hausdorff_whole)] for r in rows]
    return ("<h2>Schemes side by side</h2><p class=note>sdf is signed-distance (shape-based) interpolation, the "
            "usual method; spline-rows and holder-rows interpolate every grid row along z from its 1D sections "
            "(Dyn, Levin and Muzaffar); cubic joins the sections by cubic curves along their metric pairs "
            "(docs/cubic.md); the others are spline subdivision with metric averages.</p>"
            + _table(cells, ["scheme", "seconds", "leave-one-out max", "leave-one-out mean", "truth: max section "
                             "error (interior)", "truth: reference sections", "truth: mesh Hausdorff (interior)",
                             "truth: mesh Hausdorff (whole, ends included)"]))


def pictures(name: str, input_stack: SliceStack, ev: Evaluation, mesh: trimesh.Trimesh, truth: Shape | None
             ) -> dict[str, str]:
    """The pictures of one structure's part of the page, as data URIs.

    Parameters
    ----------
    name : str
        The structure's name, in the titles.
    input_stack : SliceStack
    ev : Evaluation
        Its figures (:func:`evaluate_reconstruction`).
    mesh : trimesh.Trimesh
    truth : analytic shape or None
        Colours the render by the distance to it.

    Returns
    -------
    dict of str to str
        ``error``, ``overlay``, ``render`` and, with leave-one-out, ``loo``.
    """
    images = {"error": error_plot(name, input_stack, ev), "overlay": overlay_plot(name, input_stack, mesh),
              "render": mesh_render(mesh, truth)}
    if _has_loo(ev):
        images["loo"] = loo_plot(name, ev)
    return images


def report_bytes(doc: ReportDocument, images: dict[str, dict[str, str]]) -> tuple[bytes, bytes]:
    """The JSON and the page of a report document, to be written together.

    Parameters
    ----------
    doc : ReportDocument
    images : dict of str to dict of str to str
        As for :func:`html_report`.

    Returns
    -------
    json, html : bytes
    """
    return (json.dumps(doc.to_json(), indent=2) + "\n").encode(), html_report(doc, images).encode()
