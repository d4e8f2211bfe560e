"""Where the independent pieces of a job run: in this process, in local
worker processes, or on any ``concurrent.futures.Executor`` (a Dask
cluster's ``Client.get_executor()`` among them).

Locally, tasks run in forked worker processes. Threads would share the
sections without copying them, but both kinds of task hold the GIL most of
the time: scikit-image's marching cubes, and the averages' numpy work on a
few thousand boundary pixels at a time (docs/scaling.md has the figures).

Every task is a pure function of plain arrays, so a task gives the same
result wherever it runs, and the way the work is cut into tasks depends
neither on where it runs nor on how many workers there are: a local run
on any number of cores and a cluster run agree exactly.
"""

import concurrent.futures
import contextlib
import gc
import math
import multiprocessing
import os
import signal
import sys

import numpy as np

from .errors import InputError

__all__ = ["Workers"]

#: Work (pixels times items) under which tasks run in this process: a pool
#: of forked workers takes a while to start, and the masks cross to it.
_LOCAL_WORK = 1 << 19

#: Tasks per worker, so that uneven tasks still keep every worker busy.
_TASKS_PER_WORKER = 1

#: Items per batch of :meth:`Workers.map_batches` at most: items cost
#: unevenly (a plane that cuts more faces, a section with a longer
#: boundary), and workers that take short batches as they finish share
#: them evenly.
_ITEMS_PER_BATCH = 8


class Workers:
    """Runs batches of independent tasks.

    Parameters
    ----------
    jobs : int, concurrent.futures.Executor or None
        The number of local worker processes (None: one per core; 1: all
        work in this process), or an executor to submit tasks to, such as
        ``dask.distributed.Client(address).get_executor()``, which is used
        as it is and not shut down.
    local_work : int, optional
        Work (pixels times items) under which a batch runs in this process
        as one task.
    """

    def __init__(self, jobs=None, *, local_work=_LOCAL_WORK):
        self.local_work = local_work
        self._given = None
        self._processes = None
        if isinstance(jobs, concurrent.futures.Executor) or hasattr(jobs, "submit"):
            self._given = jobs
            self.count = _executor_size(jobs)
            return
        if jobs is None:
            jobs = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise InputError(f"jobs must be a positive integer or an executor, got {jobs!r}")
        self.count = jobs

    @property
    def local(self):
        """Whether the tasks run here and in local worker processes, not on
        a given executor."""
        return self._given is None

    @classmethod
    def of(cls, jobs):
        """A context manager giving the Workers for ``jobs``: ``jobs``
        itself if it is one (its owner closes it), else new ones, closed on
        exit."""
        return contextlib.nullcontext(jobs) if isinstance(jobs, cls) else cls(jobs)

    def __enter__(self):
        return self

    def __exit__(self, kind, value, traceback):
        if kind is not None and not issubclass(kind, Exception):  # Ctrl-C, SIGTERM: do not wait for tasks
            self._stop_processes()
        self.close()

    def close(self):
        self.release_processes()

    def release_processes(self):
        """Shut the local worker processes down (they return their memory);
        later tasks start new ones."""
        if self._processes is not None:
            self._processes.shutdown()
            self._processes = None

    def _stop_processes(self):
        """End the local worker processes now, their tasks unfinished."""
        pool, self._processes = self._processes, None
        if pool is None:
            return
        # The executor's manager thread must be gone before the interpreter
        # exits: concurrent.futures' exit hook would otherwise write to the
        # wake-up pipe that thread is closing, and print an EBADF traceback.
        manager = getattr(pool, "_executor_manager_thread", None)
        stop = getattr(pool, "terminate_workers", None)  # Python 3.14
        if stop is not None:
            stop()
        else:  # before 3.14 the executor has no public way to stop its workers
            workers = list(getattr(pool, "_processes", {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for process in workers:
                process.terminate()
            for process in workers:
                process.join(timeout=5)
        if manager is not None:
            manager.join(timeout=5)

    def split(self, n, work, *, most=None):
        """Cut ``n`` consecutive items into ranges ``(start, stop)``, one per
        task: one range when the work is small or there is one worker.
        ``most``: items per range at most, where a range's items cost
        unevenly; the ranges are then as many as a multiple of the
        workers, which take them as they finish."""
        if n == 0:
            return []
        if self.count == 1 or work < self.local_work:
            return [(0, n)]
        tasks = self.count * _TASKS_PER_WORKER
        if most is not None:
            tasks *= -(-n // (most * tasks))
        tasks = min(n, tasks)
        bounds = [round(k * n / tasks) for k in range(tasks + 1)]
        return [(a, b) for a, b in zip(bounds, bounds[1:]) if b > a]

    def map_batches(self, fn, items, work):
        """``fn(batch)`` of consecutive batches of ``items`` (cut by
        :meth:`split`, ``work`` as there, at most ``_ITEMS_PER_BATCH``
        each), each returning a list with one result per item: the results
        of all the items, in order."""
        return self.start_batches(fn, items, work)()

    def start_batches(self, fn, items, work):
        """:meth:`map_batches` started, not awaited: returns a function of
        no arguments that waits for the results and returns them. Work
        that stays in this process runs when it is called."""
        batches = [items[a:b] for a, b in self.split(len(items), work, most=_ITEMS_PER_BATCH)]
        results = self.start(fn, batches)
        return lambda: [r for chunk in results() for r in chunk]

    def map(self, fn, tasks, *args):
        """``[fn(task, *args) for task in tasks]``, in parallel when there is
        more than one task; bool arrays in the tasks and results (through
        lists and tuples) travel as bits."""
        return self.start(fn, tasks, *args)()

    def start(self, fn, tasks, *args):
        """:meth:`map` started, not awaited: returns a function of no
        arguments that waits for the results and returns them. A single
        task runs in this process, when it is called."""
        tasks = list(tasks)
        if len(tasks) <= 1:
            return lambda: [fn(task, *args) for task in tasks]
        executor = self._pool()
        call, args = _OnBits(fn), _to_bits(args, {})
        futures = [executor.submit(call, _to_bits(task, {}), *args) for task in tasks]
        return lambda: [_from_bits(f.result(), {}) for f in futures]

    def as_done(self, fn, tasks, args=(), fits=None):
        """``(k, fn(tasks[k], *args))`` for every task, each as soon as it
        is done: the tasks start in order, one per worker, each only while
        ``fits(ks)`` says that the tasks ``ks`` (those running and it) fit
        together (a task always starts where none runs); bool arrays
        travel as bits, as for :meth:`map`."""
        executor = self._pool()
        call, sent = _OnBits(fn), _to_bits(tuple(args), {})
        following, running = 0, {}
        while following < len(tasks) or running:
            while following < len(tasks) and len(running) < self.count and (
                    not running or fits is None or fits([*running.values(), following])):
                running[executor.submit(call, _to_bits(tasks[following], {}), *sent)] = following
                following += 1
            done, _ = concurrent.futures.wait(list(running), return_when=concurrent.futures.FIRST_COMPLETED)
            for future in done:
                yield running.pop(future), _from_bits(future.result(), {})

    def _pool(self):
        if self._given is not None:
            return self._given
        if self._processes is None:
            # fork where there is one: workers need not import the caller's
            # main module again (a script without a main guard would run
            # twice), and they start at once.
            methods = multiprocessing.get_all_start_methods()
            context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
            self._processes = concurrent.futures.ProcessPoolExecutor(self.count, mp_context=context,
                                                                     initializer=_start_worker,
                                                                     initargs=(os.getpid(),))
            if context.get_start_method() == "fork":
                # Fork the workers now, with the garbage collector's view of
                # the heap frozen: a worker's collections would otherwise
                # write to every object it inherited, and copy the pages.
                gc.freeze()
                try:
                    self._processes.submit(int).result()
                finally:
                    gc.unfreeze()
        return self._processes


class _Bits:
    """A bool array as it travels to and from a worker: its bits, an
    eighth of the bytes to pickle, pipe and read (packing and unpacking
    cost less than the bytes they save)."""

    __slots__ = ("shape", "bits")

    def __init__(self, array):
        self.shape = array.shape
        self.bits = np.packbits(array, axis=None)

    def array(self):
        return np.unpackbits(self.bits, count=math.prod(self.shape)).reshape(self.shape).view(bool)


def _to_bits(x, memo):
    """``x`` with every bool array in it (through lists and plain tuples) as
    _Bits; one array met twice is one _Bits (``memo``), so it arrives as
    one array."""
    if isinstance(x, np.ndarray) and x.dtype == bool and x.ndim:
        if id(x) not in memo:
            memo[id(x)] = _Bits(x)
        return memo[id(x)]
    if type(x) in (list, tuple):
        return type(x)(_to_bits(v, memo) for v in x)
    return x


def _from_bits(x, memo):
    """The inverse of :func:`_to_bits`."""
    if isinstance(x, _Bits):
        if id(x) not in memo:
            memo[id(x)] = x.array()
        return memo[id(x)]
    if type(x) in (list, tuple):
        return type(x)(_from_bits(v, memo) for v in x)
    return x


class _OnBits:
    """A task function called on arrays sent as bits, its result sent back
    the same way. It keeps the function's name (a Dask task's key)."""

    def __init__(self, fn):
        self.fn = fn
        self.__name__ = getattr(fn, "__name__", "task")

    def __call__(self, task, *args):
        return _to_bits(self.fn(_from_bits(task, {}), *_from_bits(args, {})), {})


def _start_worker(parent):
    # Ctrl-C reaches the whole process group: the parent handles it (and
    # stops the workers); a worker forked from a parent that turns SIGTERM
    # into an exception just ends on it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _die_with_parent(parent)
    # One thread per worker: the workers are already one per core.
    from ._manifold import use_one_thread

    use_one_thread()


def _die_with_parent(parent):
    """Linux: the kernel ends this worker when its parent (process
    ``parent``) dies, whatever the parent's death (prctl PR_SET_PDEATHSIG)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the call
        os._exit(1)


def _executor_size(executor):
    size = getattr(executor, "_max_workers", None)
    if size:
        return int(size)
    client = getattr(executor, "_client", None)  # dask.distributed's ClientExecutor
    if client is not None:
        return max(sum(client.nthreads().values()), 1)
    return 2
