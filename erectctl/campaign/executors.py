"""Where the chunks of a campaign run: a local process pool or a Dask cluster.

Both executors take the spec and the chunks (lists of ``(run index, Task,
values)``) and yield ``(chunk id, rows)`` as chunks complete, in whatever
order they complete; the caller sorts.  The work of a chunk is
:func:`erectctl.campaign.worker.run_chunk` in both, so the results are the
same bit for bit whatever the executor and the number of workers (the runs
are deterministic and nothing depends on their order).

* :class:`LocalExecutor`: a :class:`concurrent.futures.ProcessPoolExecutor`
  with ``workers`` processes (default: every core).  Where the platform has
  it and the calling process runs one thread only, the workers are forked
  from the caller after it has loaded the compiled functions once (a 10 ms
  warm-up run), so they start warm at no cost and a script needs no
  ``if __name__ == "__main__"`` guard; otherwise (threads running, e.g. in a
  notebook kernel, or no ``fork``) they are started with ``spawn``, and each
  imports the package and loads the compiled functions from numba's cache
  once.
* :class:`DaskExecutor`: a :class:`distributed.Client` on a running Dask
  scheduler (``tcp://host:port``) or a client given by the caller (e.g. on a
  :class:`distributed.LocalCluster`).  Each chunk is one task.  The workers must import the
  same version of
  erectctl (the package must be installed where they run); one thread per
  worker process suits the runs (they hold the GIL).

Faults:

* the local workers ignore SIGINT (the parent alone handles Ctrl-C and stops
  them) and end when their parent dies, also on SIGKILL: on Linux the kernel
  sends them SIGKILL (``prctl(PR_SET_PDEATHSIG)``), and everywhere a thread
  of each worker ends it once its parent is gone; an interrupted or failed
  campaign terminates them at once instead of waiting for their chunks.
* Dask: the spec travels inside each task (a few kB, pickled), never as
  scattered data, so the scheduler can run a task again on any worker, also
  on one that replaced the only worker of the cluster; the rows of a chunk
  come to the client as soon as it completes and its future is released
  then, so a worker lost later costs no recomputation of chunks already
  received (nor, a fortiori, of those written).

Layer: campaign.  Imports nothing of the package at module level (the
worker functions on first use); dask is imported by :class:`DaskExecutor` only.
"""

import concurrent.futures as cf
import multiprocessing
import os
import re
import signal
import threading
import time
import uuid

from ..errors import ParameterError

__all__ = ["LocalExecutor", "DaskExecutor", "make_executor", "default_workers", "start_method",
           "check_scheduler_address", "PARENT_POLL_S"]

#: How often a local worker checks that its parent still runs [s] (where the
#: kernel's parent-death signal is not available, or was set too late).
PARENT_POLL_S = 0.5
_PR_SET_PDEATHSIG = 1
# [protocol://]host:port, the host a name, IPv4 or [IPv6] address
_ADDRESS = re.compile(r"^(?:(tcp|tls|ws|wss|ucx|inproc)://)?"
                      r"(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


def default_workers():
    """Every core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def check_scheduler_address(address, name="scheduler"):
    """``address`` if it is a Dask scheduler address ``[protocol://]host:port``.

    Checked before anything is connected or written.

    Raises
    ------
    ParameterError
        Naming ``name``, the value and the expected form.
    """
    if not isinstance(address, str):
        raise ParameterError(f"{name} = {address!r} has type {type(address).__name__}; "
                             f"expected an address tcp://host:port or a distributed.Client")
    match = _ADDRESS.match(address.strip())
    if match is None or not 1 <= int(match.group(3)) <= 65535:
        raise ParameterError(f"{name} = {address!r} is not a Dask scheduler address: expected "
                             f"tcp://host:port (port 1-65535), e.g. tcp://10.0.0.5:8786")
    return address.strip()


def _watch_parent(parent):
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != parent:
            os._exit(1)


def _init_local_worker(parent):
    """Initializer of a local worker: ignore SIGINT, default SIGTERM, end with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):      # not Linux: the thread below does it
        pass
    if os.getppid() != parent:               # the parent died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="erectctl-parent-watch").start()


def _run_local_chunk(spec, chunk_id, items, metrics=None):
    from .worker import run_chunk
    return chunk_id, run_chunk(spec, items, metrics)


def _run_dask_chunk(spec, chunk_id, items, metrics=None):
    from .worker import run_chunk
    return chunk_id, run_chunk(spec, items, metrics)


def start_method():
    """``"fork"`` where it is safe (POSIX, one thread in this process), else ``"spawn"``."""
    if "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1:
        return "fork"
    return "spawn"


class LocalExecutor:
    """A pool of ``workers`` local processes (default :func:`default_workers`).

    Parameters
    ----------
    workers : int, optional
    method : {"fork", "spawn", "forkserver"}, optional
        How the workers start (default :func:`start_method`).
    """

    name = "local"

    def __init__(self, workers=None, method=None):
        cores = default_workers()
        self.notes = []
        if workers is None:
            workers = cores
        else:
            from .._validate import check_int
            workers = check_int("workers", workers, 1, 2**31 - 1)
            if workers > cores:
                self.notes.append(f"workers = {workers}: capped at the {cores} "
                                  f"core{'s' if cores != 1 else ''} this process may use")
                workers = cores
        self.workers = workers
        self.method = method
        self._pool = None

    def describe(self):
        return f"{self.workers} local worker process{'es' if self.workers > 1 else ''}"

    def run(self, spec, chunks, metrics=None):
        """Yield ``(chunk id, rows)`` as the chunks ``{id: items}`` complete (``metrics``:
        further metrics of each run, see :func:`erectctl.campaign.worker.run_task`)."""
        if not chunks:
            return
        workers = min(self.workers, len(chunks))
        method = self.method or start_method()
        if method == "fork":
            from .worker import warm_up
            warm_up()           # the forked workers inherit the loaded functions
        self._pool = cf.ProcessPoolExecutor(max_workers=workers,
                                            mp_context=multiprocessing.get_context(method),
                                            initializer=_init_local_worker,
                                            initargs=(os.getpid(),))
        try:
            futures = {self._pool.submit(_run_local_chunk, spec, cid, items, metrics)
                       for cid, items in sorted(chunks.items())}
            for fut in cf.as_completed(futures):
                futures.discard(fut)
                yield fut.result()
        except BaseException:           # an interrupt, a failure, or the caller's close()
            self.close(wait=False)
            raise
        self.close()

    def close(self, wait=True):
        """Stop the pool.  ``wait=False``: queued chunks are cancelled and the workers
        terminated at once (their running chunks are lost; those written are kept)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if wait:
            pool.shutdown(wait=True)
            return
        # the pool's own processes (concurrent.futures has no public terminate)
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            try:
                proc.terminate()
            except (OSError, ValueError, AttributeError):
                pass
        for proc in processes:
            try:
                proc.join(1.0)
            except (OSError, ValueError, AssertionError):
                pass


class DaskExecutor:
    """The chunks as tasks of a Dask distributed cluster.

    Parameters
    ----------
    scheduler : str or distributed.Client
        The scheduler's address (``tcp://host:port``) or a connected client
        (which is left open).
    """

    name = "dask"

    def __init__(self, scheduler):
        if isinstance(scheduler, str) or scheduler is None:
            scheduler = check_scheduler_address(scheduler)
        self.scheduler = scheduler
        self.notes = []
        self._client = None
        self._own = False
        self._futures = {}

    def describe(self):
        client = self._connect()
        n = len(client.scheduler_info().get("workers", {}))
        return f"Dask cluster at {client.scheduler.address} ({n} worker{'s' if n != 1 else ''})"

    def _connect(self):
        if self._client is None:
            import dask
            from distributed import Client
            if isinstance(self.scheduler, str):
                # dask's own setting (distributed.comm.timeouts.connect, 30 s by default)
                timeout = dask.config.get("distributed.comm.timeouts.connect")
                try:
                    self._client = Client(self.scheduler, timeout=timeout)
                except (OSError, TimeoutError) as exc:
                    raise RuntimeError(f"cannot reach the Dask scheduler at "
                                       f"{self.scheduler}: {' '.join(str(exc).split())}"
                                       ) from None
                self._own = True
            else:
                self._client = self.scheduler
        return self._client

    def run(self, spec, chunks, metrics=None):
        """Yield ``(chunk id, rows)`` as the chunks ``{id: items}`` complete (``metrics``:
        further metrics of each run, see :func:`erectctl.campaign.worker.run_task`)."""
        if not chunks:
            return
        from distributed import as_completed
        client = self._connect()
        token = uuid.uuid4().hex[:12]     # fresh keys: never a result of an earlier run
        try:
            # the spec is an argument of each task (not scattered data, which
            # dies with the worker holding it): any worker can rerun any task
            for cid, items in sorted(chunks.items()):
                self._futures[cid] = client.submit(
                    _run_dask_chunk, spec, cid, items, metrics,
                    key=f"erectctl-campaign-{token}-{cid:05d}", pure=False, retries=0)
            # results come to the client as they complete; a chunk in hand is released
            # at once, so that no worker keeps it, or computes it again when its
            # worker is lost
            done = as_completed(list(self._futures.values()), with_results=True)
            for fut, result in done:
                if fut.status in ("lost", "pending"):
                    # its result went with a lost worker: the scheduler computes it
                    # again, and it comes back through the iterator
                    done.add(fut)
                    continue
                if fut.status != "finished":    # cancelled: e.g. the scheduler was lost
                    if client.status != "running":
                        raise RuntimeError(f"lost the Dask scheduler (client {client.status})")
                    raise (result if isinstance(result, BaseException)
                           else RuntimeError(f"task {fut.key} is {fut.status}"))
                self._futures.pop(result[0], None)
                fut.release()
                yield result
        finally:
            self.close()

    def close(self):
        """Cancel what is still queued; close the client if this executor opened it."""
        futures, self._futures = list(self._futures.values()), {}
        client = self._client
        if client is not None and futures:
            try:
                client.cancel(futures)
            except Exception:           # a client whose scheduler is gone: nothing to cancel
                pass
        if self._own and client is not None:
            self._client = None
            self._own = False
            client.close()


def make_executor(workers=None, scheduler=None):
    """A :class:`DaskExecutor` for a ``scheduler`` (address or client), else a
    :class:`LocalExecutor`; connects to nothing yet.

    Raises
    ------
    ParameterError
        A ``scheduler`` that is not an address (:func:`check_scheduler_address`)
        or ``workers`` that is not a positive integer.
    """
    if scheduler is not None:
        return DaskExecutor(scheduler)
    return LocalExecutor(workers)
