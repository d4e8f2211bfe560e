"""Where the work runs: in this process, in local processes, on Dask.

Every way must give the same bytes: the tasks are pure and the way work is
cut into tasks does not depend on where it runs.
"""

import numpy as np
import pytest
from _shapes import annulus, disk

from reconstruct import Grid, Section, SliceStack, _workers, reconstruct
from reconstruct._workers import Workers
from reconstruct.mesh import mesh_stack

GRID = Grid.covering((-1, -1, 1, 1), 0.02)


def _stack(n=7):
    z = np.linspace(0.0, 1.0, n)
    sections = [Section.from_geometry(annulus(0.2 + 0.05 * np.sin(3 * v), 0.6 + 0.2 * v), GRID) for v in z]
    return SliceStack(z, sections)


def _same(a, b):
    assert np.array_equal(a.stack.z, b.stack.z)
    assert all(np.array_equal(x.mask, y.mask) for x, y in zip(a.stack.sections, b.stack.sections))
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    assert np.array_equal(a.mesh.faces, b.mesh.faces)


def test_split_keeps_small_work_here_and_covers_every_item():
    w = Workers(2)
    assert w.split(10, work=1000) == [(0, 10)]
    assert Workers(1).split(10, work=1 << 40) == [(0, 10)]
    ranges = w.split(10, work=1 << 40)
    assert len(ranges) == 2 and ranges[0][0] == 0 and ranges[-1][1] == 10
    assert all(a[1] == b[0] for a, b in zip(ranges, ranges[1:]))
    assert w.split(0, work=1 << 40) == []
    for n, most, count in [(97, 8, 14), (8, 8, 2), (3, 8, 2), (1, 8, 1), (17, 1, 18)]:
        ranges = w.split(n, work=1 << 40, most=most)
        assert len(ranges) == min(count, n) and ranges[0][0] == 0 and ranges[-1][1] == n
        assert all(a[1] == b[0] for a, b in zip(ranges, ranges[1:])) and all(b - a <= max(most, 1) for a, b in ranges)
    assert w.split(97, work=1000, most=8) == [(0, 97)]


def _squares(batch):
    return [x * x for x in batch]


def test_batches_give_every_item_in_order_wherever_they_run():
    items = list(range(11))
    with Workers.of(2) as w:
        assert w.map_batches(_squares, items, work=1 << 40) == [x * x for x in items]  # two batches, two processes
    assert Workers(1).map_batches(_squares, items, work=1 << 40) == [x * x for x in items]
    assert Workers(2).map_batches(_squares, [], work=1 << 40) == []


def test_started_batches_give_their_results_when_asked():
    """start_batches hands back the map's results later: the pool's work
    runs meanwhile, and work that stays here runs only when asked for."""
    items = list(range(11))
    with Workers.of(2) as w:
        pending = w.start_batches(_squares, items, work=1 << 40)
        assert pending() == [x * x for x in items]
    ran = []
    pending = Workers(1).start_batches(lambda batch: ran.append(batch) or _squares(batch), items, work=1 << 40)
    assert ran == []
    assert pending() == [x * x for x in items] and ran == [items]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_bad_jobs(bad):
    with pytest.raises(ValueError, match="jobs must be a positive integer or an executor"):
        Workers(bad)


def test_local_processes_give_the_serial_result():
    stack = _stack()
    serial = reconstruct(stack, levels=2, jobs=1)
    with _workers.Workers(2, local_work=0) as workers:  # a pool even for this small stack
        parallel = reconstruct(stack, levels=2, jobs=workers)
    assert parallel.report.settings.workers == 2
    _same(serial, parallel)


def test_slabs_weld_into_the_whole_volume_mesh():
    """Slabs share their boundary layer; the welded mesh has the same faces
    as the mesh of the whole volume, and vertices equal to float32 rounding
    of marching cubes' coordinates."""
    from reconstruct import _slabs as mesh_module

    stack = _stack().refine("chaikin", 2, jobs=1)
    whole = mesh_stack(stack, jobs=1)
    slabs = mesh_stack(stack, jobs=1, slab_voxels=3 * (GRID.shape[0] + 2) * (GRID.shape[1] + 2))
    assert len(mesh_module._slabs(len(stack) + 2, 3)) > 5
    assert slabs.is_watertight and len(slabs.faces) == len(whole.faces)
    assert slabs.volume == pytest.approx(whole.volume, rel=1e-9)
    assert np.allclose(np.sort(slabs.vertices, axis=0), np.sort(whole.vertices, axis=0), atol=1e-6 * 0.02)


def test_runs_and_gaps_in_slabs():
    empty = Section(np.zeros(GRID.shape, bool), GRID)
    sections = [Section.from_geometry(disk(0.5), GRID)] * 3 + [empty] + [Section.from_geometry(disk(0.3), GRID)] * 2
    stack = SliceStack(np.arange(6) * 0.1, sections)
    mesh = mesh_stack(stack, jobs=1, slab_voxels=2 * (GRID.shape[0] + 2) * (GRID.shape[1] + 2))
    assert mesh.is_watertight and len(mesh.split(only_watertight=False)) == 2


@pytest.mark.slow
def test_dask_cluster_gives_the_local_result():
    distributed = pytest.importorskip("distributed")
    stack = _stack()
    slab_voxels = 4 * (GRID.shape[0] + 2) * (GRID.shape[1] + 2)  # cut into slabs even at this size
    local = reconstruct(stack, levels=2, jobs=1)
    local_mesh = mesh_stack(local.stack, jobs=1, slab_voxels=slab_voxels)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        with distributed.get_task_stream(client) as stream:
            with Workers(client.get_executor(), local_work=0) as workers:  # tasks even at this size
                remote = reconstruct(stack, levels=2, jobs=workers)
                remote_mesh = mesh_stack(remote.stack, jobs=workers, slab_voxels=slab_voxels)
        assert remote.report.settings.workers == 2
        # the averages and the slabs ran as tasks, on both workers
        names = {t["key"].split("-")[0] for t in stream.data}
        assert {"_metric_spline_span", "_mesh_slab"} <= names
        assert len({t["worker"] for t in stream.data}) == 2
    _same(local, remote)
    assert np.array_equal(local_mesh.vertices, remote_mesh.vertices)
    assert np.array_equal(local_mesh.faces, remote_mesh.faces)


def test_masks_travel_as_bits_and_come_back_the_same():
    from reconstruct._workers import _Bits, _from_bits, _to_bits

    rng = np.random.default_rng(3)
    mask = rng.random((37, 29)) > 0.4
    task = [(mask, 1.5), (mask, None), ("key", (rng.random((2, 2)) > 0.5, np.arange(3)))]
    sent = _to_bits(task, {})
    assert isinstance(sent[0][0], _Bits) and sent[0][0] is sent[1][0]  # one array, one _Bits
    assert sent[0][0].bits.nbytes == -(-mask.size // 8)
    back = _from_bits(sent, {})
    assert back[0][0] is back[1][0] and back[0][0].dtype == bool and back[0][0].flags.c_contiguous
    assert np.array_equal(back[0][0], mask) and np.array_equal(back[2][1][0], task[2][1][0])
    assert back[0][1] == 1.5 and back[2][0] == "key" and back[2][1][1] is task[2][1][1]  # other values as they were


def test_a_worker_runs_manifold3d_on_one_thread_and_keeps_every_cpu():
    """In a fresh process, as in a new worker: after ``use_one_thread`` the
    process may still use every CPU, and manifold3d's work on a large mesh
    starts no thread."""
    import os
    import subprocess
    import sys

    if not hasattr(os, "sched_getaffinity") or not os.path.isdir("/proc/self/task"):
        pytest.skip("no CPU affinity or thread list here")
    code = """
import os, numpy as np, trimesh, manifold3d
from reconstruct._manifold import use_one_thread
cpus = os.sched_getaffinity(0)
use_one_thread()
assert os.sched_getaffinity(0) == cpus, "affinity not restored"
threads = len(os.listdir("/proc/self/task"))
m = trimesh.creation.icosphere(subdivisions=6)
mesh = manifold3d.Mesh(vert_properties=m.vertices.astype(np.float32), tri_verts=m.faces.astype(np.uint32))
assert manifold3d.Manifold(mesh).volume() > 4
print(threads, len(os.listdir("/proc/self/task")))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == out[1]


def test_an_interrupt_stops_the_workers_and_their_manager_thread():
    # The manager thread must have ended before the interpreter exits, or
    # concurrent.futures' exit hook races it on the wake-up pipe (EBADF).
    import threading
    import time

    before = set(threading.enumerate())
    with pytest.raises(KeyboardInterrupt), Workers(2) as w:
        pool = w._pool()
        processes = list(pool._processes.values())
        pool.submit(time.sleep, 30)
        raise KeyboardInterrupt
    assert not any(p.is_alive() for p in processes)
    assert [t.name for t in set(threading.enumerate()) - before if t.is_alive()] == []


@pytest.mark.parametrize("span", [2, 4, 64])
def test_a_linear_step_does_not_depend_on_its_cuts(monkeypatch, span):
    """A linear step's tasks see the input sets beside them, so every
    model has the box it has in one task over the whole stack: any cut,
    serial or on workers, gives the same sets and edges bit for bit. Here
    the average of the first two sets changes by a pixel (a tie between
    equidistant nearest pixels) when the second one's model is made on a
    box without the third; the disk is a part that needs links."""
    from shapely.geometry import box

    from reconstruct import section as section_module

    a = box(-0.38, -0.33, 0.44, 0.18).difference(box(-0.09, 0.0, 0.05, 0.07))
    b, c = box(-0.46, -0.53, 0.2, 0.11), box(-0.11, -0.55, 0.18, 0.5)
    shapes = [a, b, c, b.union(disk(0.1, (0.75, 0.75))), a.union(disk(0.12, (0.7, 0.7))), c]
    stack = SliceStack(np.arange(len(shapes), dtype=float), [Section.from_geometry(g, GRID) for g in shapes])
    whole = stack.refine("linear", 1, jobs=1)
    monkeypatch.setattr(section_module, "_SPAN", span)
    with Workers(2, local_work=0) as workers:
        cut = [stack.refine("linear", 1, jobs=1), stack.refine("linear", 1, jobs=workers)]
    for other in cut:
        for x, y in zip(whole.sections, other.sections):
            assert np.array_equal(x.mask, y.mask)
            ex, ey = x._known_edge(), y._known_edge()  # none for an average part by part
            assert (ex is None) == (ey is None)
            assert ex is None or all(np.array_equal(u, v) for u, v in zip(ex, ey))
