"""Where the work runs: in this process, in local processes, on Dask.

Every way must give the same bytes: the tasks are pure and the way work is
cut into tasks does not depend on where it runs.
"""

import numpy as np
import pytest

from _shapes import annulus, disk
from reconstruct import Grid, Section, SliceStack, reconstruct
from reconstruct import _workers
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


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_bad_jobs(bad):
    with pytest.raises(ValueError, match="jobs must be a positive integer or an executor"):
        Workers(bad)


def test_local_processes_give_the_serial_result(monkeypatch):
    stack = _stack()
    serial = reconstruct(stack, levels=2, jobs=1)
    monkeypatch.setattr(_workers, "_LOCAL_WORK", 0)  # a pool even for this small stack
    parallel = reconstruct(stack, levels=2, jobs=2)
    assert parallel.report["settings"]["workers"] == 2
    _same(serial, parallel)


def test_slabs_weld_into_the_whole_volume_mesh(monkeypatch):
    """Slabs share their boundary layer; the welded mesh has the same faces
    as the mesh of the whole volume, and vertices equal to float32 rounding
    of marching cubes' coordinates."""
    from reconstruct import mesh as mesh_module

    stack = _stack().refine("chaikin", 2, jobs=1)
    whole = mesh_stack(stack, jobs=1)
    monkeypatch.setattr(mesh_module, "_SLAB_VOXELS", 3 * (GRID.shape[0] + 2) * (GRID.shape[1] + 2))
    slabs = mesh_stack(stack, jobs=1)
    assert len(mesh_module._slabs(len(stack) + 2, 3)) > 5
    assert slabs.is_watertight and len(slabs.faces) == len(whole.faces)
    assert slabs.volume == pytest.approx(whole.volume, rel=1e-9)
    assert np.allclose(np.sort(slabs.vertices, axis=0), np.sort(whole.vertices, axis=0), atol=1e-6 * 0.02)


def test_runs_and_gaps_in_slabs(monkeypatch):
    from reconstruct import mesh as mesh_module

    empty = Section(np.zeros(GRID.shape, bool), GRID)
    sections = [Section.from_geometry(disk(0.5), GRID)] * 3 + [empty] + [Section.from_geometry(disk(0.3), GRID)] * 2
    stack = SliceStack(np.arange(6) * 0.1, sections)
    monkeypatch.setattr(mesh_module, "_SLAB_VOXELS", 2 * (GRID.shape[0] + 2) * (GRID.shape[1] + 2))
    mesh = mesh_stack(stack, jobs=1)
    assert mesh.is_watertight and len(mesh.split(only_watertight=False)) == 2


@pytest.mark.slow
def test_dask_cluster_gives_the_local_result(monkeypatch):
    from reconstruct import mesh as mesh_module

    distributed = pytest.importorskip("distributed")
    stack = _stack()
    # cut into tasks and slabs even at this size
    monkeypatch.setattr(mesh_module, "_SLAB_VOXELS", 4 * (GRID.shape[0] + 2) * (GRID.shape[1] + 2))
    local = reconstruct(stack, levels=2, jobs=1)
    monkeypatch.setattr(_workers, "_LOCAL_WORK", 0)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        with distributed.get_task_stream(client) as stream:
            remote = reconstruct(stack, levels=2, jobs=client.get_executor())
        assert remote.report["settings"]["workers"] == 2
        # the averages and the slabs ran as tasks, on both workers
        names = {t["key"].split("-")[0] for t in stream.data}
        assert {"metric_average_pairs", "_mesh_slab"} <= names
        assert len({t["worker"] for t in stream.data}) == 2
    _same(local, remote)
