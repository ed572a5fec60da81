"""Torch's CPU threads per process, so that processes sharing cores do not oversubscribe them.

Torch starts as many threads as the machine has cores in every process. Two trainers on two
cores then run four busy threads that preempt each other at every small kernel: on this
project's 2-core machine two runs at once took 5.6 times as long as one (64.6 s against
11.6 s), and 1.2 times as long (13.8 s) with one thread each. Each process therefore takes
its share: the cores it may use divided by the processes that compute at the same time.

A run outside a sweep cannot know how many others share its cores ("point several trainers
at one server" is one of the design's uses), so it takes ``STANDALONE`` threads unless told.
"""

from __future__ import annotations

import os

STANDALONE = 1
"""Torch threads of a trainer outside a sweep when ``--torch-threads`` is unset. Two runs of
two threads each oversubscribe two cores (5.6x one run's wall time, against 1.2x with one
thread each), and with other work on the cores one run of two threads took 13 times as long
as one of one thread (BENCHMARKS.md, "A run of its own: torch threads")."""


def available_cores() -> int:
    """The cores this process may run on (its affinity, e.g. a container's CPU set)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def share(processes: int) -> int:
    """One process's threads when ``processes`` processes compute at once (at least 1)."""
    return max(1, available_cores() // max(1, processes))


def use_threads(threads: int) -> None:
    """Sets torch's intra-op threads; 0 leaves torch's own default (one per core).

    Inter-op threads are left alone: they can be set only once per process, before any
    parallel work, which a sweep worker running its second run has already done, and the
    models here run one op at a time.
    """
    if threads > 0:
        import torch

        torch.set_num_threads(threads)


def current() -> int:
    """Torch's intra-op threads in this process now."""
    import torch

    return int(torch.get_num_threads())
