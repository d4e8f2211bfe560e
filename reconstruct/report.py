"""Error reports: a JSON a program can parse and one HTML page a person can read.

The page is self-contained (images embedded as data URIs, styles inline) and
opens offline. Pictures: error against z with the input z marked, input
sections overlaid with the reconstruction's contours, the mesh rendered off
screen (coloured by the distance to the truth when it is known), and for a
convergence study a log-log plot.
"""

import base64
import html
import io
import json
import math

import numpy as np

__all__ = ["evaluate_reconstruction", "report_bytes", "html_report", "convergence_plot"]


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


def evaluate_reconstruction(input_stack, result, *, scheme, levels, truth=None, spacing=None, loo=True,
                            max_loo=8, mesh_samples=60_000):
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

    Returns
    -------
    dict
        ``reconstruction`` (the pipeline's report), ``leave_one_out``,
        ``truth`` and the timings of the evaluation.
    """
    import time

    from . import evaluate

    out = {"reconstruction": result.report}
    t0 = time.perf_counter()
    out["leave_one_out"] = evaluate.leave_one_out(input_stack, scheme=scheme, levels=levels,
                                                  max_sections=max_loo) if loo else None
    if truth is not None:
        spacing = spacing or float(np.min(np.diff(input_stack.z)))
        out["truth"] = {"shape": truth.name, "spacing": spacing,
                        "sections": evaluate.truth_sections(result.stack, truth, spacing),
                        "mesh": evaluate.mesh_to_truth(result.mesh, truth, spacing, samples=mesh_samples)}
    out["evaluation_seconds"] = time.perf_counter() - t0
    return out


# --- pictures -------------------------------------------------------------------------


def error_plot(name, input_stack, ev):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    fid = ev["reconstruction"]["input_fidelity"]["per_section"]
    ax.plot([r["z"] for r in fid], [r["hausdorff"] for r in fid], "s", ms=5, color="tab:gray",
            label="input vs mesh section")
    if ev.get("leave_one_out") and ev["leave_one_out"]["per_section"]:
        rows = ev["leave_one_out"]["per_section"]
        ax.plot([r["z"] for r in rows], [r["hausdorff"] for r in rows], "o", color="tab:orange",
                label="leave-one-out")
    if ev.get("truth"):
        rows = [r for r in ev["truth"]["sections"]["per_z"] if math.isfinite(r["hausdorff"])]
        ax.plot([r["z"] for r in rows], [r["hausdorff"] for r in rows], "-", color="tab:blue",
                label="refined section vs truth")
        lo, hi = ev["truth"]["sections"]["interior"]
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


def overlay_plot(name, input_stack, mesh, count=4):
    from .mesh import mesh_section

    plt = _plt()
    idx = [i for i, s in enumerate(input_stack.sections) if s is not None and not s.is_empty]
    pick = [idx[int(round(k))] for k in np.linspace(0, len(idx) - 1, min(count, len(idx)))]
    fig, axes = plt.subplots(1, len(pick), figsize=(3.4 * len(pick), 3.4), squeeze=False)
    g = input_stack.grid
    extent = (g.bounds[0], g.bounds[2], g.bounds[1], g.bounds[3])
    for ax, i in zip(axes[0], pick):
        S = input_stack.sections[i]
        ax.imshow(S.mask, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=2.5, interpolation="nearest")
        geom = mesh_section(mesh, input_stack.z[i])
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
    rows = ev["leave_one_out"]["per_section"]
    fig, ax = plt.subplots(figsize=(7.5, 3.0))
    ax.bar([str(r["index"]) for r in rows], [r["hausdorff"] for r in rows], color="tab:orange")
    ax.set_xlabel("dropped input section (index)")
    ax.set_ylabel("Hausdorff distance")
    ax.set_title(f"{name}: leave-one-out error")
    return _png(fig)


def convergence_plot(study):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    h = [r["spacing"] for r in study["rows"]]
    ax.loglog(h, [r["max"] for r in study["rows"]], "o-", label="max")
    ax.loglog(h, [r["mean"] for r in study["rows"]], "s--", label="mean")
    ref = study["rows"][0]["max"] * (np.array(h) / h[0])
    ax.loglog(h, ref, ":", color="gray", label="order 1")
    ax.set_xlabel("slice spacing h")
    ax.set_ylabel("Hausdorff distance to the truth")
    fit = "undefined" if study["fit_order"] is None else f"{study['fit_order']:.2f}"
    ax.set_title(f"{study['shape']}, {study['scheme']}: fitted order {fit}")
    ax.legend(fontsize=8)
    return _png(fig)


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
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:.4g}"
    return str(v)


#: Components listed one by one in a report; the rest are counted by genus.
_LARGEST = 5


def genus_counts(per_component):
    """``"9 of genus 0, 1 of genus 14"``: a mesh's components counted by
    genus (the per-component list of :func:`reconstruct.mesh.mesh_figures`,
    which may hold hundreds)."""
    counts = {}
    for c in per_component:
        counts[c["genus"]] = counts.get(c["genus"], 0) + 1
    return ", ".join(f"{n} of genus {g}" for g, n in sorted(counts.items())) or "none"


def _structure_html(name, ev, images):
    rec = ev["reconstruction"]
    m = rec["mesh"]
    parts = [f"<h2>{html.escape(name)}</h2>"]
    parts.append(_table([
        ["faces", m["faces"]], ["vertices", m["vertices"]], ["watertight", m["watertight"]],
        ["volume", m["volume"]], ["surface area", m["area"]], ["components", m["components"]],
        ["components by genus", genus_counts(m["per_component"])],
        [f"largest {min(len(m['per_component']), _LARGEST)} (volume, genus, Euler characteristic)",
         "; ".join(f"{c['volume']:.4g}, genus {c['genus']}, χ {c['euler']}" for c in m["per_component"][:_LARGEST])],
        ["bounding box", " .. ".join(", ".join(f"{v:.4g}" for v in b) for b in m["bounds"])],
    ], ["mesh", "value"]))
    t = dict(rec["timings"])
    t["evaluation"] = ev.get("evaluation_seconds", 0.0)
    parts.append(_table([[k, v] for k, v in t.items()], ["stage", "seconds"]))
    fid = rec["input_fidelity"]
    parts.append("<h3>Fidelity at the input</h3><p class=note>Hausdorff distance between every input section "
                 "and the mesh's cross-section at its z. An interpolating scheme (linear) keeps every input "
                 "section; an approximating one (Chaikin, B-splines) keeps the first and last of each run.</p>")
    parts.append(_table([[r["z"], r["hausdorff"]] for r in fid["per_section"]] +
                        [["max", fid["max"]], ["mean", fid["mean"]]], ["z", "Hausdorff"]))
    loo = ev.get("leave_one_out")
    if loo and loo["per_section"]:
        note = (f"{len(loo['per_section'])} of the {loo['interior']} interior sections were dropped, evenly "
                "spaced (a sample, to keep the report fast)." if loo["sampled"] else
                f"Every one of the {loo['interior']} interior sections was dropped in turn.")
        parts.append("<h3>Leave-one-out</h3><p class=note>Each interior input section is dropped, the object is "
                     f"reconstructed from the others, and the dropped section is compared with the reconstruction "
                     f"at its z: how well the method interpolates <em>this</em> data. {note}</p>")
        empties = sum(r.get("empty", False) for r in loo["per_section"])
        if empties:
            parts.append(f"<p class=bad>{empties} of the dropped sections were reconstructed as empty "
                         "(infinitely far): the neighbouring sections do not overlap enough for this scheme.</p>")
        parts.append(_table([[r["index"], r["z"], r["hausdorff"], r["dice"]] for r in loo["per_section"]] +
                            [["max", "", loo["max"], ""], ["mean", "", loo["mean"], loo["mean_dice"]]],
                            ["section", "z", "Hausdorff", "Dice"]))
        parts.append(f'<img alt="leave-one-out error" src="{images["loo"]}">')
    tr = ev.get("truth")
    if tr:
        s, mt = tr["sections"], tr["mesh"]
        lo, hi = s["interior"]
        parts.append(f"<h3>Against the truth ({html.escape(tr['shape'])})</h3>")
        rows = [["refined sections vs true sections, max over all z", s["max"]],
                [f"refined sections vs true sections, max over z in [{lo:.4g}, {hi:.4g}]", s["max_interior"]],
                ["mesh to surface, two-sided Hausdorff, whole", mt["whole"]["hausdorff"]],
                ["mesh to surface, mean distance, whole", mt["whole"]["mean"]],
                [f"mesh to surface, two-sided Hausdorff, z in [{lo:.4g}, {hi:.4g}]", mt["interior"]["hausdorff"]],
                [f"mesh to surface, mean distance, z in [{lo:.4g}, {hi:.4g}]", mt["interior"]["mean"]]]
        if s["reference"]:
            rows.append(["reference sections (" + ", ".join(f"{r['z']:.4g}" for r in s["reference"]) + "), max",
                         s["reference_max"]])
        parts.append(_table(rows, ["figure", "value"]))
    parts.append(f'<img alt="error against z" src="{images["error"]}">')
    parts.append(f'<img alt="input sections and reconstructed contours" src="{images["overlay"]}">')
    parts.append(f'<img alt="mesh rendering" src="{images["render"]}">')
    return "".join(parts)


def html_report(doc, images, title="reconstruct report"):
    """The self-contained page for a report document."""
    s = doc["settings"]
    units = ", units " + html.escape(doc["input"]["units"]) if doc["input"]["units"] else ""
    head = (f"<h1>{html.escape(title)}</h1><p>Input <code>{html.escape(doc['input']['path'])}</code> "
            f"({html.escape(doc['input']['kind'])}{units}); "
            f"scheme <b>{html.escape(str(s['scheme']))}</b>, {s['levels']} levels"
            + (f", pixel size {doc['input']['pixel_size']:g}" if doc["input"].get("pixel_size") else "")
            + f"; reconstruct {html.escape(doc['version'])}.</p>")
    notes = "".join(f"<p class=note>{html.escape(n)}</p>" for n in doc["input"].get("notes", []))
    body = "".join(_structure_html(name, ev, images[name]) for name, ev in doc["structures"].items())
    extra = doc.get("comparison")
    if extra:
        body = _comparison_html(extra) + body
    return (f"<!doctype html><html lang=en><head><meta charset=utf-8><title>{html.escape(title)}</title>"
            f"<style>{_STYLE}</style></head><body>{head}{notes}{body}<script>{_CHECK}</script></body></html>")


def _comparison_html(cmp):
    rows = []
    for r in cmp:
        rows.append([r["scheme"], r["seconds"], math.inf if r.get("loo_max") is None else r["loo_max"],
                     math.inf if r.get("loo_mean") is None else r["loo_mean"], r.get("truth_max_interior"),
                     r.get("truth_reference_max"), r.get("mesh_hausdorff_interior")])
    return ("<h2>Schemes side by side</h2><p class=note>sdf is signed-distance (shape-based) interpolation, the "
            "usual method; spline-rows and holder-rows interpolate every grid row along z from its 1D sections "
            "(Dyn, Levin and Muzaffar); the others are spline subdivision with metric averages.</p>"
            + _table([[("" if v is None else v) for v in r] for r in rows],
                     ["scheme", "seconds", "leave-one-out max", "leave-one-out mean", "truth: max section error "
                      "(interior)", "truth: reference sections", "truth: mesh Hausdorff (interior)"]))


def pictures(name, input_stack, ev, mesh, truth):
    images = {"error": error_plot(name, input_stack, ev), "overlay": overlay_plot(name, input_stack, mesh),
              "render": mesh_render(mesh, truth)}
    if ev.get("leave_one_out") and ev["leave_one_out"]["per_section"]:
        images["loo"] = loo_plot(name, ev)
    return images


def _finite(v):
    """The document with infinite or NaN numbers as null (strict JSON)."""
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def report_bytes(doc, images):
    """``(json bytes, html bytes)`` of a report, to be written together."""
    return ((json.dumps(_finite(doc), indent=2, default=_jsonable) + "\n").encode(),
            html_report(doc, images).encode())


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    raise TypeError(type(v).__name__)
