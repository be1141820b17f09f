"""
Real-time priority for the loop nodes: SCHED_FIFO for every thread of the process.

The standard practice for a control loop on Linux (ros2_control's controller manager does the
same): with root or CAP_SYS_NICE the process's threads (the executor and the middleware's) are
put in the SCHED_FIFO class, so ordinary processes, however busy, no longer delay them; the
kernel's real-time throttling still leaves them a share.  Without the permission nothing
changes and the caller logs why.  No rclpy here.
"""

import os


def raise_priority(priority, pid=None):
    """
    Put every thread of a process under SCHED_FIFO at ``priority``.

    Parameters
    ----------
    priority : int
        1..99 (0 does nothing).
    pid : int, optional
        The process (default this one).

    Returns
    -------
    tuple
        ``(ok, message)``: ``ok`` True when every thread now runs under SCHED_FIFO; the
        message says what was done or why not.

    """
    priority = int(priority)
    if priority <= 0:
        return False, 'real-time priority off (realtime_priority 0)'
    if not hasattr(os, 'sched_setscheduler'):
        return False, 'SCHED_FIFO is not available on this system'
    lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not lo <= priority <= hi:
        return False, 'priority %d is outside SCHED_FIFO [%d, %d]' % (priority, lo, hi)
    pid = os.getpid() if pid is None else int(pid)
    try:
        threads = sorted(int(t) for t in os.listdir('/proc/%d/task' % pid))
    except OSError:
        threads = [pid]
    done = 0
    for tid in threads:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            done += 1
        except ProcessLookupError:
            continue  # the thread ended meanwhile
        except PermissionError:
            return False, ('SCHED_FIFO %d not permitted (needs root or CAP_SYS_NICE); running '
                           'at normal priority' % priority)
        except OSError as exc:
            return False, 'SCHED_FIFO %d refused: %s; running at normal priority' % (
                priority, exc)
    return True, 'running under SCHED_FIFO priority %d (%d threads)' % (priority, done)


def current_policy(pid=0):
    """
    Return the scheduling policy name and priority of a thread (``pid`` 0: this one).

    Parameters
    ----------
    pid : int
        Thread or process id.

    Returns
    -------
    tuple
        ``('SCHED_FIFO' | 'SCHED_OTHER' | ..., priority)``.

    """
    names = {getattr(os, n): n for n in ('SCHED_OTHER', 'SCHED_FIFO', 'SCHED_RR',
                                         'SCHED_BATCH', 'SCHED_IDLE') if hasattr(os, n)}
    policy = os.sched_getscheduler(pid)
    return names.get(policy, str(policy)), os.sched_getparam(pid).sched_priority
