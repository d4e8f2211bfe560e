"""Meshing a stack slab by slab: marching cubes per slab, manifold3d's
certificate of each slab where it is meshed (in pieces closed by cones
over their open loops), and the weld along the layers slabs share.

The public entry is :func:`reconstruct.mesh.mesh_stack`, which documents
why this is exactly the mesh of the whole volume.
"""

from typing import NamedTuple

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from skimage import measure

from . import _manifold
from ._distance import compiled
from ._workers import Workers
from .errors import MeshError
from .volume import far_distance, layer_plan, mesh_volume, padded_origin


def mesh_slabs(stack, *, jobs, slab_voxels, piece_faces):
    """:func:`reconstruct.mesh.mesh_stack`'s work (see there). The mesh's
    ``metadata["certificate"]`` says what certified it: ``"slabs"``, each
    slab's own certificate and an exact weld, or ``"manifold3d"``, the
    whole mesh passed through manifold3d."""
    pieces = slab_meshes(stack, jobs=jobs, slab_voxels=slab_voxels, piece_faces=piece_faces)
    volume = sum(p.volume for p in pieces if p is not None)
    certified = all(p.certified for p in pieces if p is not None)
    vertices, faces, welded = _weld(pieces)
    if not (welded and certified):
        mesh = certified_whole(vertices, faces, merge=not welded)
        mesh.metadata["certificate"] = "manifold3d"
        return mesh
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    if volume < 0:
        mesh.invert()
    mesh.metadata["certificate"] = "slabs"
    return mesh


def slab_meshes(stack, *, jobs, slab_voxels, piece_faces):
    """The :class:`_SlabMesh` of every slab of about ``slab_voxels`` voxels
    (None where no surface passes), in z order, not yet welded."""
    plan = layer_plan(stack)
    grid = stack.grid
    layers = slab_voxels // ((grid.shape[0] + 2) * (grid.shape[1] + 2))
    # A small stack is cut too, so that workers share it; the cut depends
    # on the stack only, so the mesh does not depend on the workers.
    layers = min(layers, max(-(-(len(plan) - 1) // _SLABS), _SLAB_LAYERS))
    slabs = _slabs(len(plan), max(layers, 1))
    tasks = [([None if i is None else stack.sections[i].mask for i, _ in plan[a:b]], [z for _, z in plan[a:b]])
             for a, b in slabs]
    with Workers.of(jobs) as workers:
        work = len(plan) * grid.shape[0] * grid.shape[1]
        # One slab per task when tasks go out: results then come back one
        # slab at a time, and no worker holds more than one slab's mesh.
        args = grid.spacing, padded_origin(grid), far_distance(grid), piece_faces
        if len(workers.split(len(tasks), work)) > 1:
            # The costliest first, so that no worker is left with a cap
            # (its faces a whole section's area) while the others wait.
            order = np.argsort(-_surface_pixels(tasks), kind="stable")
            pieces = [None] * len(tasks)
            for k, piece in zip(order, workers.map(_mesh_slab, [tasks[k] for k in order], *args)):
                pieces[k] = piece
        else:
            pieces = [_mesh_slab(task, *args) for task in tasks]
        # Meshing is the last step that needs worker processes: let their
        # memory go before the largest step that follows.
        workers.release_processes()
    return list(pieces)


def _surface_pixels(tasks):
    """For every slab task ``(masks, z)``: the pixels its surface crosses,
    about what its faces number: those that change from each layer to the
    next, and those beside a pixel of the other side within a layer (a
    None mask is empty)."""
    out = np.zeros(len(tasks), np.int64)
    for t, (masks, _) in enumerate(tasks):
        for k, m in enumerate(masks):
            if m is None:
                continue
            out[t] += np.count_nonzero(m[1:] != m[:-1]) + np.count_nonzero(m[:, 1:] != m[:, :-1])
            for other in masks[k - 1:k] + masks[k + 1:k + 2]:
                out[t] += np.count_nonzero(m) if other is None else np.count_nonzero(m != other)
    return out


#: At least this many slabs, while each keeps _SLAB_LAYERS layers (the
#: layer two slabs share is meshed twice).
_SLABS = 8
_SLAB_LAYERS = 8


def _slabs(n, layers):
    """Ranges of layers ``[a, b)``, consecutive ones sharing one layer."""
    if n <= layers + 1:
        return [(0, n)]
    starts = list(range(0, n - 1, layers))
    return [(a, min(a + layers + 1, n)) for a in starts]


class _SlabMesh(NamedTuple):
    """The mesh of one slab, open where the slab was cut from its neighbours."""

    vertices: np.ndarray  #: (V, 3) float, physical (x, y, z)
    faces: np.ndarray  #: (F, 3) int32 (half the bytes to send back)
    first: np.ndarray  #: indices of the vertices on the slab's first layer
    last: np.ndarray  #: and on its last
    bottom: np.ndarray  #: (E, 2) int, the open edges on the first layer, as the faces run them
    top: np.ndarray  #: (E, 2) int, and on the last
    volume: float  #: the signed volume under its faces (the slabs' add up to the mesh's)
    certified: bool  #: whether manifold3d certified it (see :func:`_certified`)


def _weld(pieces):
    """One triangle soup from the slab meshes, each vertex of a shared
    layer taken once. Returns ``(vertices, faces, welded)``; ``welded`` is
    False if the two sides of a shared layer did not match exactly, in
    their vertices or in their open edges (then manifold3d merges by
    position instead). The list of pieces is emptied as they are copied
    into the result, so that at most one is held twice."""
    if not any(p is not None for p in pieces):
        raise MeshError("the surface has no faces", status="Empty")
    remap, kept, offset, welded = [None] * len(pieces), [None] * len(pieces), 0, True
    for k, piece in enumerate(pieces):
        if piece is None:
            continue
        n = len(piece.vertices)
        keep, index = np.ones(n, bool), np.empty(n, np.int64)
        before = pieces[k - 1] if k else None
        if before is not None and len(piece.first):
            a = np.lexsort(before.vertices[before.last, :2].T)
            b = np.lexsort(piece.vertices[piece.first, :2].T)
            if len(a) == len(b) and np.array_equal(before.vertices[before.last[a], :2],
                                                   piece.vertices[piece.first[b], :2]):
                keep[piece.first] = False
                index[piece.first[b]] = remap[k - 1][before.last[a]]
            else:
                welded = False
        index[keep] = np.arange(offset, offset + np.count_nonzero(keep))
        offset += np.count_nonzero(keep)
        if not keep.all():
            welded &= _opposite(remap[k - 1][before.top], index[piece.bottom], offset)
        remap[k], kept[k] = index, keep
    vertices = np.empty((offset, 3), np.float64)
    faces = np.empty((sum(len(p.faces) for p in pieces if p is not None), 3), np.int64)
    v = f = 0
    for k in range(len(pieces)):
        piece, pieces[k] = pieces[k], None
        if piece is None:
            continue
        added = piece.vertices[kept[k]]
        vertices[v:v + len(added)] = added
        faces[f:f + len(piece.faces)] = remap[k][piece.faces]
        v, f = v + len(added), f + len(piece.faces)
        remap[k] = kept[k] = None
    pieces.clear()
    return vertices, faces, welded


def _opposite(edges, others, n):
    """Whether two sets of directed edges on vertices ``0 .. n - 1`` are the
    same edges, run in opposite directions."""
    return len(edges) == len(others) and np.array_equal(np.sort(edges[:, 0] * n + edges[:, 1]),
                                                        np.sort(others[:, 1] * n + others[:, 0]))


def _mesh_slab(task, spacing, origin, far, piece_faces):
    """The :class:`_SlabMesh` of one slab, given as ``(masks, z)`` of its
    layers, or None if no surface passes it."""
    masks, z = task
    if all(m is None for m in masks):
        return None
    volume, read = mesh_volume(masks, spacing, far)
    if not read.any():
        return None
    # In index space, so that a vertex on a grid plane has its integer
    # coordinate exactly; scaled below as scikit-image scales (float64).
    # Only the cubes the surface crosses make faces: the mask lets
    # scikit-image pass over the others.
    verts, faces, _, _ = measure.marching_cubes(volume, level=0.0, gradient_direction="ascent",
                                                allow_degenerate=False, mask=read)
    del volume, read
    verts = verts.astype(np.float64)
    z = np.asarray(z, dtype=np.float64)
    layer = verts[:, 0]
    k = np.clip(np.floor(layer).astype(np.intp), 0, len(z) - 1)
    frac = layer - k
    # frac == 0 gives z[k] itself: a vertex on a shared layer lands on the
    # same point from both of its slabs.
    zs = z[k] + frac * (z[np.minimum(k + 1, len(z) - 1)] - z[k])
    xy = verts[:, 1:] * np.asarray(spacing, np.float64)
    xyz = np.column_stack([origin[1] + xy[:, 1], origin[0] + xy[:, 0], zs])
    n = len(xyz)
    first, last = np.flatnonzero(layer == 0), np.flatnonzero(layer == len(z) - 1)
    bottom, top = _open_edges(faces, n, among=first), _open_edges(faces, n, among=last)
    pieces = _pieces(faces, layer, verts[:, 1], piece_faces)
    certified = _certified(xyz, faces, pieces, np.concatenate([bottom, top]), min(spacing) / 4)
    return _SlabMesh(xyz, faces, first, last, bottom, top, signed_volume(xyz, faces), certified)


def _open_edges(faces, n, *, among=None):
    """The edges of ``faces`` (on ``n`` vertices) that no face runs the
    other way, as ``(E, 2)`` int64 in the faces' order; only those between
    vertices ``among``, if given."""
    on = np.zeros(n, bool)
    on[slice(None) if among is None else among] = True
    return _open_edges_kernel(np.require(faces, np.int64, "CW"), on)


@compiled("i8[:, ::1](i8[:, ::1], b1[::1])")
def _open_edges_kernel(faces, on):
    # Every directed edge between vertices ``on`` listed under its tail (a
    # counting sort): a vertex has a handful, so the edge back from the
    # head is found among the head's few.
    n = on.size
    start = np.zeros(n + 1, np.int64)
    for f in range(faces.shape[0]):
        for c in range(3):
            a, b = faces[f, c], faces[f, (c + 1) % 3]
            if on[a] and on[b]:
                start[a + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:n].copy()
    heads = np.empty(start[n], np.int64)
    for f in range(faces.shape[0]):
        for c in range(3):
            a, b = faces[f, c], faces[f, (c + 1) % 3]
            if on[a] and on[b]:
                heads[fill[a]] = b
                fill[a] += 1
    out = np.empty((start[n], 2), np.int64)
    count = 0
    for f in range(faces.shape[0]):
        for c in range(3):
            a, b = faces[f, c], faces[f, (c + 1) % 3]
            if not (on[a] and on[b]):
                continue
            back = False
            for k in range(start[b], start[b + 1]):
                if heads[k] == a:
                    back = True
                    break
            if not back:
                out[count, 0], out[count, 1] = a, b
                count += 1
    return out[:count].copy()


def _within(keys, among):
    """Which ``keys`` occur in ``among`` (int64 arrays): ``np.isin`` by a
    sort, several times faster here than its default on millions of keys."""
    if len(among) == 0:
        return np.zeros(len(keys), bool)
    among = np.sort(among)
    at = np.minimum(np.searchsorted(among, keys), len(among) - 1)
    return among[at] == keys


def _pieces(faces, layer, row, budget):
    """A piece number for every face: runs of whole layers of cubes of at
    most ``budget`` faces, and a layer with more (a flat cap) cut into
    bands of rows of cubes. ``layer``, ``row``: the vertices' index
    coordinates. No face lies in a grid plane, so the lowest corner of a
    face says which cube it is in."""
    cube = np.floor(layer[faces].min(axis=1)).astype(np.intp)
    cuts = _cuts(np.bincount(cube), budget)
    piece = np.searchsorted(cuts, cube, side="right") - 1
    count = len(cuts) - 1
    for p in np.flatnonzero(np.bincount(piece) > budget):
        inside = np.flatnonzero(piece == p)
        rows = np.floor(row[faces[inside]].min(axis=1)).astype(np.intp)
        band = np.searchsorted(_cuts(np.bincount(rows), budget), rows, side="right") - 1
        piece[inside[band > 0]] = count + band[band > 0] - 1
        count += int(band.max())
    return piece


def _cuts(counts, budget):
    """Where to cut a run of layers with ``counts`` faces each into pieces of
    at most ``budget`` faces (a layer with more is a piece of its own):
    ``[0, ..., len(counts)]``, no piece empty."""
    cuts, held = [0], 0
    for c, k in enumerate(counts.tolist()):
        if held and k and held + k > budget:
            cuts.append(c)
            held = 0
        held += k
    cuts.append(len(counts))
    return cuts


def _certified(vertices, faces, pieces, outer, rise):
    """Whether manifold3d certifies a slab's mesh, piece by piece, as it is.

    Every piece is closed by cones over the loops of its open edges (see
    :func:`_cones`) and must be a closed, oriented 2-manifold to manifold3d
    with no vertex merged, split or removed. The pieces' open edges, but
    for the slab's own (``outer``), must pair up: each the same edge as
    one of another piece, run the other way. Closed pieces glued along
    matching edges make a slab that is closed but for ``outer``.
    """
    n = len(vertices)
    order = np.argsort(pieces, kind="stable")
    ends = np.cumsum(np.bincount(pieces))
    opened = []
    for start, stop in zip(np.concatenate([[0], ends[:-1]]), ends):
        if stop == start:
            continue
        piece = faces[order[start:stop]]
        edges = _open_edges(piece, n)
        if not _closes(vertices, piece, edges, rise):
            return False
        opened.append(edges)
    edges = np.concatenate(opened)
    keys = edges[:, 0] * n + edges[:, 1]
    ordered = np.sort(keys)
    if np.any(ordered[1:] == ordered[:-1]):  # an edge open in two pieces
        return False
    inner = edges[~_within(keys, outer[:, 0] * n + outer[:, 1])]
    return len(inner) == len(edges) - len(outer) and _opposite(inner, inner, n)


def _closes(vertices, faces, open_edges, rise):
    """Whether ``faces``, closed by a cone over every loop of their open
    edges, is a closed, oriented 2-manifold that manifold3d takes as it is
    (no vertex merged, split or removed)."""
    used = np.flatnonzero(np.bincount(faces.ravel(), minlength=len(vertices)))
    local = np.empty(len(vertices), np.int64)
    local[used] = np.arange(len(used))
    vertices, faces = vertices[used], local[faces]
    if len(open_edges):
        cones = _cones(vertices, local[open_edges], len(vertices), rise)
        if cones is None:
            return False
        vertices, faces = np.concatenate([vertices, cones[0]]), np.concatenate([faces, cones[1]])
    try:
        manifold = _manifold.to_manifold(vertices, faces)
    except MeshError:
        return False
    return manifold.num_vert() == len(vertices) and manifold.num_tri() == len(faces)


def _cones(vertices, edges, first, rise):
    """Close every loop of open edges by a cone: an apex ``rise`` above the
    mean of the loop's vertices, and a triangle from it over
    every edge, run the other way. Returns ``(apexes, triangles)``, the
    apexes numbered from ``first``; None if the edges are not simple loops
    (every vertex left and entered once).

    A cone is a disc, which is all that certification asks of a cap (the
    loops need not be flat: a band of a cap has loops on two planes). Flat
    caps would need the loops triangulated, a third of the time of
    certifying the slab."""
    heads, tails = edges[:, 0], edges[:, 1]
    on_loops, head = np.unique(heads, return_inverse=True)
    if len(on_loops) != len(heads) or not np.array_equal(on_loops, np.sort(tails)):
        return None
    tail = np.searchsorted(on_loops, tails)
    graph = coo_matrix((np.ones(len(edges)), (head, tail)), shape=(len(on_loops), len(on_loops)))
    _, loop = connected_components(graph, directed=True, connection="weak")
    size = np.bincount(loop)
    apexes = np.column_stack([np.bincount(loop, vertices[on_loops, k]) / size for k in range(3)])
    apexes[:, 2] += rise
    return apexes, np.column_stack([first + loop[head], tails, heads])


def certified_whole(vertices, faces, merge=True):
    """Pass a triangle soup through manifold3d, which certifies a closed,
    oriented 2-manifold (or names what is wrong) and collapses degenerate
    triangles; the result is turned outward.

    ``merge``: let manifold3d first merge coincident vertices along open
    edges (smoothing, decimation; a slab weld that did not match). manifold3d
    goes first: a pair of coincident, opposite triangles (which decimation
    can leave) is a fin it resolves, while deleting one of the pair
    beforehand would open the surface.
    """
    if len(faces) == 0:
        raise MeshError("the surface has no faces", status="Empty")
    manifold = _manifold.to_manifold(vertices, faces, merge=merge)
    del vertices, faces  # the largest step follows; the caller holds no copy
    out = _manifold.to_trimesh(manifold)
    if _manifold.volume(manifold) < 0:
        out.invert()
    return out


def edge_uses(faces, n_vertices):
    """The edges of triangles ``faces`` (F, 3) int on ``n_vertices``:
    the undirected ones as sorted unique keys ``lo * n_vertices + hi``, the
    number of faces using each, and whether a directed edge is used twice
    (two faces running it the same way)."""
    # The kernel's signature takes writeable arrays: a read-only one is copied.
    keys, uses, twice = _edge_uses(np.require(faces, np.int64, "CW"), int(n_vertices))
    return keys, uses, bool(twice)


@compiled("Tuple((i8[::1], i8[::1], b1))(i8[:, ::1], i8)")
def _edge_uses(faces, n):
    # Every directed edge listed under its lower vertex (a counting sort):
    # a vertex has a handful, sorted in place, so no sort of all the edges
    # is needed. Each entry is 2 * (higher vertex) + (1 if it runs down).
    start = np.zeros(n + 1, np.int64)
    for f in range(faces.shape[0]):
        for c in range(3):
            start[min(faces[f, c], faces[f, (c + 1) % 3]) + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:n].copy()
    entry = np.empty(3 * faces.shape[0], np.int64)
    for f in range(faces.shape[0]):
        for c in range(3):
            a, b = faces[f, c], faces[f, (c + 1) % 3]
            lo = min(a, b)
            entry[fill[lo]] = 2 * max(a, b) + (1 if a > b else 0)
            fill[lo] += 1
    keys = np.empty(entry.size, np.int64)
    uses = np.empty(entry.size, np.int64)
    count = 0
    twice = False
    for v in range(n):
        s, e = start[v], start[v + 1]
        for i in range(s + 1, e):
            x = entry[i]
            j = i - 1
            while j >= s and entry[j] > x:
                entry[j + 1] = entry[j]
                j -= 1
            entry[j + 1] = x
        i = s
        while i < e:
            j = i + 1
            while j < e and entry[j] >> 1 == entry[i] >> 1:
                twice = twice or entry[j] == entry[j - 1]
                j += 1
            keys[count] = v * n + (entry[i] >> 1)
            uses[count] = j - i
            count += 1
            i = j
    return keys[:count].copy(), uses[:count].copy(), twice


def volumes_and_area(vertices, faces):
    """The signed volume of the tetrahedron from the origin to every face
    (their sum is the enclosed volume of a closed mesh) and the total area
    of the faces, in one pass over them."""
    # The kernel's signature takes writeable arrays: a read-only one is copied.
    return _volumes_and_area(np.require(vertices, np.float64, "CW"), np.require(faces, np.int64, "CW"))


@compiled("Tuple((float64[:], float64))(float64[:, ::1], int64[:, ::1])")
def _volumes_and_area(vertices, faces):
    volumes = np.empty(faces.shape[0])
    area = 0.0
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        x0, y0, z0 = vertices[a, 0], vertices[a, 1], vertices[a, 2]
        x1, y1, z1 = vertices[b, 0], vertices[b, 1], vertices[b, 2]
        x2, y2, z2 = vertices[c, 0], vertices[c, 1], vertices[c, 2]
        volumes[f] = (x0 * (y1 * z2 - z1 * y2) - y0 * (x1 * z2 - z1 * x2) + z0 * (x1 * y2 - y1 * x2)) / 6.0
        ux, uy, uz = x1 - x0, y1 - y0, z1 - z0
        vx, vy, vz = x2 - x0, y2 - y0, z2 - z0
        cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        area += 0.5 * np.sqrt(cx * cx + cy * cy + cz * cz)
    return volumes, area


def signed_volume(vertices, faces):
    """The enclosed volume of a closed mesh (see :func:`volumes_and_area`)."""
    return float(volumes_and_area(vertices, faces)[0].sum())
