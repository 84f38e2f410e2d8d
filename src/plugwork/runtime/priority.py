"""What a loop paced to the wall clock asks of the operating system and the interpreter."""

from __future__ import annotations

import logging
import os
import sys
from contextlib import contextmanager
from typing import Iterator

log = logging.getLogger("plugwork.runtime")

#: the loop thread's real-time priority (SCHED_FIFO), where the system grants it, and the
#: rebuild worker's, below it
LOOP_PRIORITY = 20
WORKER_PRIORITY = 10
#: how soon a thread holding the interpreter hands it over (s); Python's default is 5 ms,
#: five cycles at 1 kHz, which a model built in a worker thread would otherwise take
SWITCH_INTERVAL_S = 5e-5


def realtime_thread() -> bool:
    """Run the calling thread (the loop) under SCHED_FIFO, as control loops do, so that other
    threads and processes never delay its wake-up, and let it take the interpreter back
    quickly. Without the right (root or CAP_SYS_NICE) it runs at normal priority and says so."""
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(LOOP_PRIORITY))
        return True
    except (AttributeError, PermissionError, OSError) as e:
        log.warning("the loop runs without real-time priority (%s): its period may stretch under load", e)
        return False


@contextmanager
def realtime(enabled: bool = True) -> Iterator[bool]:
    """`realtime_thread()` for a block, then the calling thread's scheduling and the switch
    interval as they were: a command run in-process (from tests, a notebook) must not leave
    its caller real-time, whose children would then starve the kernel's own threads (fsync
    that waits for writeback that never runs)."""
    if not enabled:
        yield False
        return
    interval = sys.getswitchinterval()
    try:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    except (AttributeError, OSError):
        policy = param = None
    try:
        yield realtime_thread()
    finally:
        sys.setswitchinterval(interval)
        if policy is not None:
            try:
                os.sched_setscheduler(0, policy, param)
            except (PermissionError, OSError):
                pass


def worker_thread() -> None:
    """Run the calling thread (the rebuild worker) under SCHED_FIFO below the loop, where the
    system grants it. At normal priority, a busy machine preempts the worker while it holds
    the interpreter, and the loop waits for it (a priority inversion: measured 2 missed
    cycles in 2 of 8 reconfigurations with both cores busy). Its work is bounded (one model)."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(WORKER_PRIORITY))
    except (AttributeError, PermissionError, OSError):
        pass  # the loop says so already when it runs without


#: the application service's nice value where the system lets it raise itself: above
#: ordinary processes (a build, a notebook), below the loop's real-time priority
SERVICE_NICE = -5


def service_priority() -> bool:
    """Run the calling thread, and the threads and processes it starts from now on, at
    SERVICE_NICE, so that the web server and the stream keep their pace on a busy machine.
    Without the right it stays as it is (and says nothing: the service only gets slower)."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, SERVICE_NICE)  # on Linux: this thread, inherited by what it starts
        return True
    except (AttributeError, PermissionError, OSError):
        return False


def ordinary_priority() -> None:
    """Back to nice 0 from a raised priority (a design search's worker, started by the service,
    is ordinary work); a priority already lowered is left as it is."""
    try:
        if os.getpriority(os.PRIO_PROCESS, 0) < 0:
            os.setpriority(os.PRIO_PROCESS, 0, 0)
    except (AttributeError, OSError):
        pass
