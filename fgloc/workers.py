"""Worker processes that die with the process that started them.

A process pool's workers (and the fork server that forks them) outlive a parent killed with
SIGKILL: nothing tells them.  :func:`die_with_parent`, called in a worker's initializer, asks
Linux to SIGKILL the worker when its own parent (the fork server) dies (``prctl
PR_SET_PDEATHSIG``) and starts a thread that ends the worker once the process that made the
pool (``parent_pid``) is gone -- on any platform.  Only the standard library here.
"""
from __future__ import annotations

import os
import signal
import threading
import time

#: How often a worker looks for the process that made its pool (s).
PARENT_POLL_S = 1.0


def die_with_parent(parent_pid: int) -> None:        # pragma: no cover - runs in the children
    """SIGKILL this process when its parent dies, and exit when ``parent_pid`` is gone."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass                                          # not Linux: the watcher below still works

    def watch():
        while True:
            time.sleep(PARENT_POLL_S)
            try:
                os.kill(parent_pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:
                pass

    threading.Thread(target=watch, name="fgloc-parent-watch", daemon=True).start()
