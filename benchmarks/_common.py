"""What the speed and memory benchmarks share: timing, fresh processes, peak memory, targets.

A script in this folder imports this module as ``_common`` (run as
``python benchmarks/NAME.py``, its folder is first on ``sys.path``).  It imports nothing
heavy, so a fresh process that imports it starts from the same memory as before.
"""

from __future__ import annotations

import multiprocessing as mp
import resource
import statistics
import time
import warnings


def median_time(func, repeats: int):
    """Median wall time of ``repeats`` calls of ``func()``, and the last call's result."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = func()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def timed_fit(pipe, X, y) -> float:
    """Seconds of ``pipe.fit(X, y)``, its warnings silenced (1e4 random centres make an
    ill-conditioned system on purpose; the benchmark measures time and memory)."""
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pipe.fit(X, y)
    return time.perf_counter() - start


def peak_rss_mib() -> float:
    """The peak resident memory of this process so far (``ru_maxrss``), in MiB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def in_fresh_process(target, *args):
    """Run ``target(*args, queue)`` in a new (spawned) process and return what it puts on
    ``queue``: its peak memory is its own, not the caller's."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=target, args=(*args, queue))
    proc.start()
    result = queue.get()
    proc.join()
    return result


def report_target(target: str, met: bool) -> None:
    """Print the target a benchmark guards and whether this run met it."""
    print(f"target: {target}: {'met' if met else 'MISSED'}")
