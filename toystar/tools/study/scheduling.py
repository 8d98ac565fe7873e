"""Where a study's runs are made: a pool of local processes or a Dask cluster; and how a
study stops (SIGINT, SIGTERM, a lost or wrong scheduler): its workers ended, the
finished rows kept, one line."""

import logging
import os
import signal
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from multiprocessing import get_context

from toystar.errors import ConfigError, ToystarError
from toystar.tools.study.runs import _init_worker, execute, execute_on_worker

log = logging.getLogger("toystar")


def available_cpus():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


class StudyInterrupted(ToystarError):
    """Ctrl-C (or SIGTERM) during a study: the workers are ended, the finished runs'
    rows kept, nothing summarised. Exit 130 (SIGINT) or 143 (SIGTERM), as a shell's."""

    exit_code = 130

    def __init__(self, message, signum=signal.SIGINT):
        super().__init__(message)
        self.exit_code = 128 + int(signum)


class _Stopped(BaseException):
    """SIGINT or SIGTERM in the study's own process (raised by its handler)."""

    def __init__(self, signum):
        super().__init__(signum)
        self.signum = signum


@contextmanager
def _stop_on_signals():
    """SIGINT and SIGTERM raise _Stopped in the main thread while the study runs (a
    SIGTERM killed it without a word and left its workers running); a second signal
    while it ends its workers is ignored. Outside the main thread: signals untouched."""
    def stop(signum, frame):
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        raise _Stopped(signum)

    try:
        previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextmanager
def _signals_blocked():
    """SIGINT and SIGTERM held back (delivered at the end): the worker processes started
    in here inherit the mask, so a Ctrl-C to the process group cannot hit one while it
    imports (a traceback on the terminal); each worker unblocks them once it ignores SIGINT."""
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _interrupted(signum, done, total, runs):
    name = signal.Signals(signum).name
    return StudyInterrupted(f"study stopped by {name} after {done} of {total} runs; no tables or figures "
                            f"written (the finished runs are kept in {runs}: run the study again to do the "
                            f"rest)", signum)


def _run_locally(specs, jobs, study, outdir, args, finished, total, runs):
    from toystar.simulation.runtime import most_threads
    from toystar.simulation.watchdog import Interrupted

    cpus = available_cpus()
    jobs = max(1, min(jobs or cpus, len(specs)))
    threads = max(1, min(cpus // jobs, most_threads()))  # (NUMBA_NUM_THREADS caps numba's pool)
    log.info("%s: %d runs in %d processes x %d numba threads, into %s/", study.title, len(specs), jobs,
             threads, outdir)
    if study.study["clock"] == "cpu" and threads > 1:
        log.warning("clock = \"cpu\" with %d numba threads per run: a run's time is the CPU time of "
                    "all its threads, more than its wall time", threads)
    done = total - len(specs)
    pool = None
    try:
        with _signals_blocked():  # the workers start with SIGINT held back (they ignore it)
            pool = ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn"),
                                       initializer=_init_worker, initargs=(threads,))
            futures = {pool.submit(execute, spec, outdir, *args): spec for spec in specs}
        for future in as_completed(futures):
            finished(futures[future], future.result())
            done += 1
    except (_Stopped, KeyboardInterrupt, Interrupted) as exc:  # a run's own Interrupted: SIGTERM to a worker
        _end_workers(pool)
        raise _interrupted(getattr(exc, "signum", signal.SIGINT), done, total, runs) from None
    except BaseException:
        _end_workers(pool)
        raise
    pool.shutdown(wait=True)


def _end_workers(pool):
    """Stop the pool now: the runs not started are cancelled and the workers killed
    (SIGKILL: a run's folder is the study's own, and the run is made again next time),
    then the pool's manager thread is joined, so that nothing outlives the study (a
    shutdown(wait=False) alone left the workers running the rest, and the study hung
    at exit half the time)."""
    if pool is None:
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        try:
            process.kill()
        except (OSError, ValueError, AttributeError):  # (already gone)
            pass
    for process in processes:
        process.join(timeout=10)
    pool.shutdown(wait=True, cancel_futures=True)


class _TaskFailed(Exception):
    def __init__(self, error, trace):
        self.error, self.trace = error, trace


class SchedulerError(ToystarError):
    """The Dask scheduler could not be reached, or went away during the study."""


# How long the scheduler has to answer: connecting and its first reply (a scheduler
# answers in milliseconds; an HTTP server or a port that swallows the bytes never does)
CONNECT_SECONDS = 10


def check_scheduler(address):
    """Refuse, in one line, a --scheduler without dask.distributed installed or whose
    address is not a Dask scheduler's (the study checks it before it writes anything)."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ConfigError(f"--scheduler {address}: the cluster needs dask.distributed "
                          "(pip install 'toystar[cluster]')") from None
    # dask logs a lost connection with a traceback of its own: the one line below says it
    for name in ("distributed", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    _probe_scheduler(address)


def _probe_scheduler(address, timeout=CONNECT_SECONDS):
    """Ask `address` who it is (Dask's "identity" call) within `timeout` seconds, before
    a Client is made: what is not a Dask scheduler (an HTTP server that waits for a
    request line, a server answering bytes Dask reads as a 3 EiB frame, an address that
    does not parse) is one line, and no half-made Client is left to time out later."""
    import asyncio

    from distributed.comm import connect

    async def identity():
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        try:
            await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), timeout)
            return await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()

    try:
        reply = asyncio.run(identity())
    except TimeoutError:
        why = f"no Dask answer within {timeout} s"
    except (_Stopped, KeyboardInterrupt):
        raise
    except BaseException as exc:  # noqa: BLE001 - a refused connection, junk bytes (MemoryError), a bad address
        first = str(exc).splitlines()[0][:200] if str(exc) else "no answer"
        why = f"{type(exc).__name__}: {first}"
    else:
        if isinstance(reply, dict) and reply.get("type") == "Scheduler":
            return
        why = "it answers, but not as a Dask scheduler"
    raise SchedulerError(f"--scheduler {address}: cannot reach a Dask scheduler there ({why})")


def _run_on_cluster(specs, address, args, finished, done, total, runs):
    """The runs on the Dask cluster at `address`, each a task of one numba thread (give
    the workers one thread each for CPU-time clocks); rows come back to this process,
    which keeps them as they arrive."""
    check_scheduler(address)
    from distributed import Client
    from distributed import as_completed as completed
    try:
        client = Client(address, timeout=f"{CONNECT_SECONDS}s", set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - whatever the address did, one line
        why = str(exc).splitlines()[0] if str(exc) else "no answer"
        raise SchedulerError(f"--scheduler {address}: cannot reach a Dask scheduler there "
                             f"({type(exc).__name__}: {why[:200]})") from None
    log.info("%d runs on the Dask cluster at %s (%d workers)", len(specs), address,
             len(client.scheduler_info().get("workers", {})))
    futures = {}
    try:
        futures = {client.submit(execute_on_worker, spec, 1, *args, key=f"toystar-study-{spec.name}",
                                 pure=False): spec for spec in specs}
        for future in completed(list(futures), loop=client.loop):
            if future.status == "error":  # the run itself failed: its own error, not the cluster's
                raise _TaskFailed(future.exception(), future.traceback())
            finished(futures[future], future.result())
            done += 1
    except _TaskFailed as failed:
        raise failed.error.with_traceback(failed.trace) from None
    except (_Stopped, KeyboardInterrupt) as exc:
        try:  # the cluster's workers stop the study's tasks (they are the cluster's processes, not ours)
            client.cancel(list(futures), force=True)
        except Exception:  # noqa: BLE001 - a cluster going away as well
            pass
        raise _interrupted(getattr(exc, "signum", signal.SIGINT), done, total, runs) from None
    except ToystarError:
        raise
    except Exception as exc:  # the scheduler or the connection went away: the tasks are lost
        raise SchedulerError(f"--scheduler {address}: the cluster went away after {done} of {total} runs "
                             f"({type(exc).__name__}); the finished runs are kept in {runs}: run the study "
                             f"again to do the rest") from None
    finally:
        try:
            client.close(timeout=5)
        except Exception:  # noqa: BLE001 - closing a client whose scheduler is gone
            pass
