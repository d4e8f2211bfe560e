"""Real closed meshes cut by parallel planes: every scheme's mesh against
the true surface, its genus and bodies against the truth's, and the
pixel-scale debris of its refined sections, beside the signed-distance
blend, in one run.

    python benchmarks/real_meshes.py --meshes DIR [--names bunny,ant] [--planes 20 40] [--pixels 1 2]
        [--schemes cubic,linear,sdf] [--samples 100000] [--jobs N] [--json FILE]

The meshes: pyvista's bundled ``ant.ply`` and ``nut.ply`` (read from the
installed package), and four scanned ones read from ``DIR`` (never part of
this repository), as these public repositories hold them:

================  =========================================================================
``bunny``         ``stanford-bunny.obj``: alecjacobson/common-3d-test-models @ 8a4f864,
                  ``data/stanford-bunny.obj`` (the Stanford bunny, Stanford 3D Scanning
                  Repository); its five holes in the base are filled by VTK's hole filter
                  (pyvista ``fill_holes``, three passes); cut along its y axis, where the
                  head splits into the ears
``nefertiti``     ``nefertiti.obj``: the same repository, ``data/nefertiti.obj`` (a scan
                  of the bust in Berlin's Egyptian Museum); closed; cut along z
``fertility``     ``fertility.off``: alecjacobson/nested_cages @ a46eef0, ``fertility.off``
                  (the AIM@SHAPE "Fertility" statue); closed, genus 4; cut along y
``horse``         ``horse.zip``: alecjacobson/common-3d-test-models @ 8a4f864,
                  ``data/horse.zip`` (its ``horse.ply``: Cyberware's horse scan); closed;
                  cut along z, where the body splits into the legs
================  =========================================================================

For example, with the repositories' snapshots as bare git directories::

    git --git-dir=C3D show 8a4f864:data/stanford-bunny.obj > DIR/stanford-bunny.obj
    git --git-dir=C3D show 8a4f864:data/nefertiti.obj > DIR/nefertiti.obj
    git --git-dir=C3D show 8a4f864:data/horse.zip > DIR/horse.zip
    git --git-dir=CAGES show a46eef0:fertility.off > DIR/fertility.off

The ant is 15 closed parts that overlap: its truth is their union
(manifold3d), 9 bodies. The nut is cut across its ring (its x axis).

Each mesh is turned so that the planes are z = const (a cyclic change of
axes, which keeps its orientation) and cut at the centres of ``planes``
equal slabs of its z extent (so no plane meets its top or bottom; the
spacing h is the extent over ``planes``). The sections, as polygons, are
written as slice JSON (``reconstruct.slicejson``) and read back by
``reconstruct.read.read_input``, so the data's default pixel applies
(``--pixels 1``) and twice it (``2``); every scheme then runs through
``reconstruct.reconstruct`` with its defaults (levels, closing ends).

Per mesh, planes, pixel and scheme, in units of h:

- ``haus``, ``mean``, ``p99``: the Hausdorff distance, the mean distance
  and the 99th percentile of the distances between the mesh and the true
  surface, both ways (``--samples`` area-uniform points on each, measured
  against the other with VTK's exact point-to-triangle distance); ``at``:
  where the largest lies along z, in sections (0 is the first, 33.4 four
  tenths of the way from section 33 to 34; beyond 0 or the last: an end);
- ``genus``, ``bodies``: the mesh's (the sum over its surfaces, and its
  surfaces of positive volume) and, in brackets, the truth's;
- ``vol %``: the volume error;
- ``sec``, ``at``: the largest Hausdorff distance between a refined
  section (between the first and the last input section) and the true
  mesh's section at its z on the same grid, and where; ``void``: the
  refined sections there that are empty where the true one is not, or
  the other way round (left out of ``sec``);
- ``pin``, ``frag``: the pixel-scale holes and parts of the refined
  sections that neither neighbouring input section has (:func:`debris`),
  summed over the refined sections;
- ``s``: the time of ``reconstruct`` (the distances and counts aside), and
  ``/sdf`` its ratio to the signed-distance blend's in the same run.

The summary lists, for each mesh, planes and pixel, where the cubic
scheme (the default) is worse than sdf, where along z each one's largest
distance lies, and the gaps where the cubic surface's changes of topology
differ from sdf's (:func:`euler_by_gap`). ``--json`` also writes every
row's figures per gap and per refined section (:func:`measure`).
"""

import argparse
import json
import math
import os
import pathlib
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

SCHEMES = ("cubic", "linear", "sdf")


@dataclass(frozen=True)
class Source:
    """Where a mesh comes from and how it is cut."""

    file: str  # in --meshes DIR, or "pyvista:NAME" for pyvista's examples folder
    member: str  # the file inside a zip archive, or ""
    order: tuple  # the original axes that become x, y, z (cyclic)
    origin: str


MESHES = {
    "bunny": Source("stanford-bunny.obj", "", (2, 0, 1),
                    "alecjacobson/common-3d-test-models @ 8a4f864, data/stanford-bunny.obj"),
    "nefertiti": Source("nefertiti.obj", "", (0, 1, 2),
                        "alecjacobson/common-3d-test-models @ 8a4f864, data/nefertiti.obj"),
    "fertility": Source("fertility.off", "", (2, 0, 1), "alecjacobson/nested_cages @ a46eef0, fertility.off"),
    "horse": Source("horse.zip", "horse.ply", (0, 1, 2),
                    "alecjacobson/common-3d-test-models @ 8a4f864, data/horse.zip (horse.ply)"),
    "ant": Source("pyvista:ant.ply", "", (2, 0, 1), "pyvista, examples/ant.ply"),
    "nut": Source("pyvista:nut.ply", "", (1, 2, 0), "pyvista, examples/nut.ply"),
}

# -- the meshes ---------------------------------------------------------------------


def read_mesh(source, folder):
    """The mesh a :class:`Source` names, as stored (trimesh, vertices merged)."""
    import io

    import pyvista
    import trimesh

    if source.file.startswith("pyvista:"):
        path = pathlib.Path(pyvista.__file__).parent / "examples" / source.file.split(":", 1)[1]
    else:
        if folder is None:
            raise SystemExit(f"{source.file}: give --meshes DIR (see the module's notes for where it comes from)")
        path = pathlib.Path(folder) / source.file
        if not path.exists():
            raise SystemExit(f"{path}: no such file ({source.origin}; see the module's notes)")
    if source.member:
        with zipfile.ZipFile(path) as archive:
            data = archive.read(source.member)
        return trimesh.load(io.BytesIO(data), file_type=pathlib.Path(source.member).suffix[1:], force="mesh")
    return trimesh.load(path, force="mesh")


def closed(mesh):
    """``(mesh, repairs)``: the mesh as one closed outward surface per body.

    Holes are filled by VTK's hole filter (pyvista's ``fill_holes``), pass
    after pass until none is left; closed parts that overlap are united by
    manifold3d. ``repairs`` says what was done.
    """
    import manifold3d
    import pyvista
    import trimesh

    repairs = []
    if not mesh.is_watertight:
        poly, passes = pyvista.wrap(mesh), 0
        while not mesh.is_watertight:
            if passes == 5:
                raise SystemExit("the mesh is still open after 5 passes of the hole filter")
            poly = poly.fill_holes(mesh.scale).triangulate().clean()
            mesh = trimesh.Trimesh(poly.points, poly.regular_faces)
            passes += 1
        repairs.append(f"holes filled (pyvista fill_holes, {passes} passes)")
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        repairs.append("faces oriented alike (trimesh fix_winding)")
    if not mesh.is_winding_consistent:
        raise SystemExit("the mesh's faces cannot be oriented alike")
    if mesh.volume < 0:
        mesh.invert()
        repairs.append("turned inside out")
    parts = mesh.split(only_watertight=False)
    if len(parts) > 1:
        solids = [manifold3d.Manifold(manifold3d.Mesh(vert_properties=np.asarray(p.vertices, np.float32),
                                                      tri_verts=np.asarray(p.faces, np.uint32))) for p in parts]
        union = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add).to_mesh()
        united = trimesh.Trimesh(np.asarray(union.vert_properties)[:, :3], np.asarray(union.tri_verts))
        if len(united.split(only_watertight=False)) < len(parts):
            mesh = united
            repairs.append(f"{len(parts)} overlapping parts united (manifold3d)")
    return mesh, repairs


def turned(mesh, order):
    """The mesh with its axes in ``order`` (a cyclic order: a rotation)."""
    import trimesh

    if tuple(order) not in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        raise ValueError(f"order {order} is not cyclic: it would mirror the mesh")
    return trimesh.Trimesh(np.asarray(mesh.vertices)[:, list(order)], mesh.faces, process=False)


def topology_of(figures):
    """``(genus, bodies, surfaces)`` of a :class:`~reconstruct.records.MeshFigures`."""
    comps = figures.per_component
    return sum(c.genus for c in comps), sum(c.volume > 0 for c in comps), len(comps)


def plane_heights(mesh, planes):
    """The centres of ``planes`` equal slabs of the mesh's z extent, and the spacing."""
    lo, hi = mesh.bounds[:, 2]
    h = (hi - lo) / planes
    return lo + (0.5 + np.arange(planes)) * h, float(h)


def read_cut(mesh, z, folder, name, pixel_factor):
    """The mesh's sections at ``z`` as slice JSON in ``folder``, read back:
    ``(stack, pixel)`` at the data's default pixel times ``pixel_factor``."""
    from reconstruct.mesh import mesh_sections
    from reconstruct.read import read_input
    from reconstruct.slicejson import geometries_to_slice_json

    path = pathlib.Path(folder) / f"{name}-{len(z)}.json"
    if not path.exists():
        doc = geometries_to_slice_json(list(zip(z.tolist(), mesh_sections(mesh, z))), metadata={"source": name})
        path.write_text(json.dumps(doc))
    default = read_input(path)
    pixel = default.pixel_size
    if pixel_factor == 1:
        return next(iter(default.stacks.values())), pixel
    again = read_input(path, pixel_size=pixel * pixel_factor)
    return next(iter(again.stacks.values())), again.pixel_size


# -- distances --------------------------------------------------------------------


def mesh_distances(mesh, truth, *, samples, seed=0):
    """Distances both ways between two meshes: ``(points, distances)`` of
    ``samples`` area-uniform points on each, measured against the other by
    VTK's exact point-to-triangle distance (as ``reconstruct.surface``
    measures a mesh against points)."""
    import pyvista
    import trimesh

    out = []
    for k, (a, b) in enumerate(((mesh, truth), (truth, mesh))):
        points, _ = trimesh.sample.sample_surface(a, samples, seed=seed + k)
        d = pyvista.PolyData(points).compute_implicit_distance(pyvista.wrap(b))["implicit_distance"]
        out.append((points, np.abs(np.asarray(d))))
    (pa, da), (pb, db) = out
    return np.concatenate([pa, pb]), np.concatenate([da, db])


def position(z, z_in):
    """Where heights ``z`` lie among the input heights, in sections:
    ``i + t`` between section i and i + 1 (0-based), below 0 or above the
    last beyond the ends (by the mean spacing). A float for a float."""
    z_in = np.asarray(z_in, float)
    z = np.asarray(z, float)
    h = (z_in[-1] - z_in[0]) / max(len(z_in) - 1, 1)
    u = np.interp(z, z_in, np.arange(len(z_in), dtype=float))
    u = np.where(z < z_in[0], (z - z_in[0]) / h, u)
    u = np.where(z > z_in[-1], len(z_in) - 1 + (z - z_in[-1]) / h, u)
    return float(u) if u.ndim == 0 else u


# -- debris -----------------------------------------------------------------------


def debris(refined, stack):
    """The pixel-scale holes and parts of every refined section strictly
    between two input sections that neither of them has, as
    :func:`reconstruct.debris.find_debris` finds them: what is left of
    them in the stack that is meshed.

    Returns
    -------
    list of (z, position, holes, parts)
        One row per refined section strictly between two input sections
        (position as :func:`position`), with its debris counts.
    """
    from reconstruct.debris import find_debris

    z_in = np.asarray(stack.z, float)
    return [(float(refined.z[n]), float(position(refined.z[n], z_in)), len(found["holes"][1]),
             len(found["parts"][1])) for n, found in find_debris(refined, stack)]


# -- one case ---------------------------------------------------------------------


def true_sections(zs, stack, truth_mesh, cache):
    """The true mesh's sections at ``zs`` on the stack's grid (``cache``
    keeps them by z)."""
    from reconstruct.mesh import mesh_sections
    from reconstruct.section import Section

    missing = [z for z in zs if z not in cache]
    if missing:
        for z, g in zip(missing, mesh_sections(truth_mesh, np.asarray(missing))):
            cache[z] = Section.from_geometry(g, stack.grid)
    return [cache[z] for z in zs]


def section_errors(result_stack, stack, truth_mesh, cache):
    """``(z, Hausdorff)`` of every refined section between the first and
    the last input section against the true mesh's section at its z, on
    the same grid."""
    from reconstruct.average import hausdorff

    inside = [(z, F) for z, F in result_stack if stack.z[0] <= z <= stack.z[-1]]
    truths = true_sections([z for z, _ in inside], stack, truth_mesh, cache)
    return [(float(z), float(hausdorff(F, T))) for (z, F), T in zip(inside, truths)]


def height_indices(mesh):
    """The index of every vertex of a closed surface for the height z:
    ``(z, index)``, 1 at a minimum or maximum, -1 at a saddle (1 - k where
    the neighbours below it form k arcs of its link), 0 elsewhere, ties of
    height broken by vertex number. The indices sum to the surface's Euler
    characteristic (piecewise-linear Morse theory), and those of the
    vertices between two heights give the change of topology there: a part
    that begins or ends counts +1, a split, a merge or a handle -1."""
    z = np.asarray(mesh.vertices)[:, 2]
    faces = np.asarray(mesh.faces)
    rank = np.empty(len(z), np.int64)
    rank[np.lexsort((np.arange(len(z)), z))] = np.arange(len(z))
    changes = np.zeros(len(z), np.int64)
    for k in range(3):
        c, a, b = faces[:, k], faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]
        straddles = (rank[a] < rank[c]) != (rank[b] < rank[c])
        changes += np.bincount(c[straddles], minlength=len(z))
    return z, 1 - changes // 2


def euler_by_gap(mesh, truth_mesh, z_in):
    """``{gap: difference}``: per gap (``floor`` of :func:`position`; -1 the
    end below, the last section's index the end above), the sum of the
    mesh's :func:`height_indices` less the true mesh's, where they differ
    (negative: a split, merge or handle more, or a part's beginning or
    end fewer)."""
    shares = []
    for m in (mesh, truth_mesh):
        z, index = height_indices(m)
        gap = np.floor(position(z, z_in)).astype(int) + 1
        shares.append(np.bincount(gap, index, len(z_in) + 1))
    diff = np.rint(shares[0] - shares[1]).astype(int)
    return {int(k) - 1: int(diff[k]) for k in np.flatnonzero(diff)}


def measure(stack, truth, scheme, *, samples, jobs, cache):
    """One scheme's row on one stack (a dict).

    Beside the table's figures: ``gaps`` and ``gap_means``, the largest
    and the mean surface distance (in h) per gap, from the end below the
    first section to the end above the last; ``euler``,
    :func:`euler_by_gap` against the truth; ``profile``, per refined section between the
    first and the last input section, its position, its section error (in
    h), its debris (holes, parts), and its parts and holes and the true
    section's."""
    from reconstruct import reconstruct
    from reconstruct.mesh import mesh_figures
    from reconstruct.section import topology

    z_in = np.asarray(stack.z, float)
    h = float(np.median(np.diff(z_in)))
    t0 = time.perf_counter()
    result = reconstruct(stack, scheme=scheme, jobs=jobs)
    seconds = time.perf_counter() - t0
    points, d = mesh_distances(result.mesh, truth["mesh"], samples=samples)
    worst = int(np.argmax(d))
    gap = np.clip(np.floor(position(points[:, 2], z_in)).astype(int), -1, len(z_in) - 1) + 1
    per_gap = np.zeros(len(z_in) + 1)
    np.maximum.at(per_gap, gap, d / h)
    gap_means = np.bincount(gap, d / h, len(z_in) + 1) / np.maximum(np.bincount(gap, minlength=len(z_in) + 1), 1)
    genus, bodies, surfaces = topology_of(mesh_figures(result.mesh))
    errors = section_errors(result.stack, stack, truth["mesh"], cache)
    finite = [r for r in errors if math.isfinite(r[1])]
    z_sec, e_sec = max(finite, key=lambda r: r[1]) if finite else (math.nan, math.nan)
    rows = {z: r for z, *r in debris(result.stack, stack)}
    sections = dict(zip(result.stack.z, result.stack.sections))
    profile = []
    for z, e in errors:
        _, pin, frag = rows.get(z, (None, 0, 0))
        profile.append([round(position(z, z_in), 4), e / h, pin, frag, *topology(sections[z].mask),
                        *topology(cache[z].mask)])
    return {
        "scheme": scheme, "levels": result.report.settings.levels, "h": h,
        "hausdorff": float(d.max() / h), "mean": float(d.mean() / h), "p99": float(np.percentile(d, 99) / h),
        "at": position(float(points[worst, 2]), z_in),
        "genus": genus, "bodies": bodies, "surfaces": surfaces,
        "volume": 100.0 * (result.mesh.volume / truth["volume"] - 1.0),
        "section": e_sec / h, "section_at": position(z_sec, z_in),
        "empty": [position(z, z_in) for z, e in errors if not math.isfinite(e)],
        "pinholes": sum(r[1] for r in rows.values()), "fragments": sum(r[2] for r in rows.values()),
        "seconds": seconds, "gaps": per_gap.tolist(), "gap_means": gap_means.tolist(),
        "euler": euler_by_gap(result.mesh, truth["mesh"], z_in), "profile": profile,
    }


def truth_of(name, folder):
    """The turned, closed true mesh of ``name`` and its figures (a dict)."""
    from reconstruct.mesh import mesh_figures

    source = MESHES[name]
    raw = read_mesh(source, folder)
    mesh, repairs = closed(raw)
    mesh = turned(mesh, source.order)
    genus, bodies, surfaces = topology_of(mesh_figures(mesh))
    return {"name": name, "mesh": mesh, "origin": source.origin, "repairs": repairs,
            "vertices": len(raw.vertices), "faces": len(raw.faces), "genus": genus, "bodies": bodies,
            "surfaces": surfaces, "volume": float(mesh.volume)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", help="the folder of the scanned meshes (see the notes)")
    parser.add_argument("--names", default=",".join(MESHES))
    parser.add_argument("--planes", type=int, nargs="+", default=[20, 40])
    parser.add_argument("--pixels", type=float, nargs="+", default=[1, 2], help="multiples of the default pixel")
    parser.add_argument("--schemes", default=",".join(SCHEMES))
    parser.add_argument("--samples", type=int, default=100_000, help="points on each surface")
    parser.add_argument("--jobs", type=int, default=None, help="worker processes (default: one per core)")
    parser.add_argument("--json", help="also write the rows, with each one's profile along z, here")
    args = parser.parse_args(argv)
    schemes = [s for s in args.schemes.split(",") if s]
    started = time.perf_counter()
    truths = [truth_of(name, args.meshes) for name in args.names.split(",")]
    print("| mesh | from | vertices | faces | made closed | genus | bodies |")
    print("|---|---|---|---|---|---|---|")
    for t in truths:
        print(f"| {t['name']} | {t['origin']} | {t['vertices']} | {t['faces']} | "
              f"{'; '.join(t['repairs']) or 'closed as stored'} | {t['genus']} | {t['bodies']} |")
    print("\n| mesh | planes | pixel | levels | scheme | haus | mean | p99 | at | genus | bodies | vol % | sec | at "
          "| void | pin | frag | s | /sdf |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|", flush=True)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for truth in truths:
            for planes in args.planes:
                z, _ = plane_heights(truth["mesh"], planes)
                for factor in args.pixels:
                    stack, pixel = read_cut(truth["mesh"], z, tmp, truth["name"], factor)
                    cache = {}
                    rows = [measure(stack, truth, scheme, samples=args.samples, jobs=args.jobs, cache=cache)
                            for scheme in schemes]
                    sdf = next((r for r in rows if r["scheme"] == "sdf"), None)
                    for r in rows:
                        r.update(mesh=truth["name"], planes=planes, pixel=pixel, factor=factor,
                                 grid=list(stack.grid.shape), truth_genus=truth["genus"],
                                 truth_bodies=truth["bodies"])
                        print(row_line(r, sdf), flush=True)
                    out.extend(rows)
    print()
    summary(out)
    print(f"\n{time.perf_counter() - started:.0f} s in all", flush=True)
    if args.json:
        meshes = [{k: v for k, v in t.items() if k != "mesh"} for t in truths]
        with open(args.json, "w") as f:
            json.dump({"meshes": meshes, "rows": out}, f, indent=1)


def row_line(r, sdf):
    """One row of the table."""
    ratio = f"{r['seconds'] / sdf['seconds']:.2f}" if sdf else "-"
    return (f"| {r['mesh']} | {r['planes']} | {r['pixel']:g} | {r['levels']} | {r['scheme']} | "
            f"{r['hausdorff']:.2f} | {r['mean']:.3f} | {r['p99']:.2f} | {r['at']:.1f} | "
            f"{r['genus']} ({r['truth_genus']}) | {r['bodies']} ({r['truth_bodies']}) | {r['volume']:+.2f} | "
            f"{r['section']:.2f} | {r['section_at']:.1f} | {len(r['empty'])} | {r['pinholes']} | "
            f"{r['fragments']} | {r['seconds']:.1f} | {ratio} |")


def summary(rows):
    """Where the cubic scheme is worse than sdf, case by case, and where
    along z: the position of each one's largest distance, and the gaps
    where the cubic surface's changes of topology differ from sdf's
    (``gap: difference`` of their :func:`euler_by_gap`, the largest three;
    negative: cubic has a split, merge or handle more there, or a part's
    beginning or end fewer)."""
    print("Where cubic is worse than sdf (cubic / sdf), and where along z:\n")
    print("| mesh | planes | pixel | haus | mean | genus off by | bodies off by | haus at (cubic; sdf) "
          "| chi, cubic - sdf, at |")
    print("|---|---|---|---|---|---|---|---|---|")
    cases = {}
    for r in rows:
        cases.setdefault((r["mesh"], r["planes"], r["factor"]), {})[r["scheme"]] = r
    for (mesh, planes, _), by in cases.items():
        if "cubic" not in by or "sdf" not in by:
            continue
        c, s = by["cubic"], by["sdf"]
        cells = []
        for key in ("hausdorff", "mean"):
            cells.append(f"**{c[key]:.3f} / {s[key]:.3f}**" if c[key] > s[key] else "-")
        for key, truth in (("genus", "truth_genus"), ("bodies", "truth_bodies")):
            off_c, off_s = abs(c[key] - c[truth]), abs(s[key] - s[truth])
            cells.append(f"**{off_c} / {off_s}**" if off_c > off_s else "-")
        if all(cell == "-" for cell in cells):
            continue
        diff = {g: c["euler"].get(g, 0) - s["euler"].get(g, 0) for g in set(c["euler"]) | set(s["euler"])}
        top = sorted(((g, v) for g, v in diff.items() if v), key=lambda kv: (-abs(kv[1]), kv[0]))[:3]
        print(f"| {mesh} | {planes} | {c['pixel']:g} | " + " | ".join(cells) +
              f" | {c['at']:.1f}; {s['at']:.1f} | {', '.join(f'{g}: {v:+d}' for g, v in top) or 'none'} |")


if __name__ == "__main__":
    main()
