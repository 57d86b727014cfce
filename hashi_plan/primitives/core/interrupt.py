"""Ctrl-C during a solve: the solver stops at its next iteration and the solve raises
``KeyboardInterrupt``, instead of the stop being taken for a failed solve.

IPOPT runs in C++, where Python's SIGINT handler cannot raise; an exception raised in a
Python callback of CasADi's is turned into a failed solve (which the grasp then solved again
by its fallback, and wrote); and a ``KeyboardInterrupt`` raised while CasADi builds a problem
was lost half the time (measured: 4 of 8 Ctrl-C 50 ms into a grasp's build). So while CasADi
builds or solves (:func:`interruptible`), SIGINT only sets a flag; the solver's iteration
callback, a CasADi ``Callback`` called once per iteration, returns 1 when it is set, so IPOPT
ends with ``User_Requested_Stop``; and the block raises ``KeyboardInterrupt`` as it ends.
CasADi has no such stop of its own; the callback is hand-written to its ``Callback``
interface.
"""

from __future__ import annotations

import contextlib
import signal
import threading

import casadi as ca

#: Ctrl-C was pressed inside an :func:`interruptible` block (shared by every solver).
REQUESTED = threading.Event()
_DEPTH = [0]  # how many interruptible blocks are open (they nest)


@contextlib.contextmanager
def interruptible():
    """While inside (in the main thread), SIGINT sets :data:`REQUESTED` instead of raising;
    the outermost block raises ``KeyboardInterrupt`` as it ends if it was set. Elsewhere
    than in the main thread signals are not delivered, and where SIGINT is ignored it stays
    ignored: nothing changes."""
    main = threading.current_thread() is threading.main_thread()
    if not main or signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        # another thread's, or a process that ignores Ctrl-C (a batch's pool worker: its
        # parent stops it): nothing to catch
        yield
        return
    outermost = _DEPTH[0] == 0
    if outermost:
        REQUESTED.clear()
        previous = signal.signal(signal.SIGINT, lambda *_: REQUESTED.set())
    _DEPTH[0] += 1
    try:
        yield
    finally:
        _DEPTH[0] -= 1
        if outermost:
            signal.signal(signal.SIGINT, previous)
    if outermost and REQUESTED.is_set():
        raise KeyboardInterrupt


class StopOnInterrupt(ca.Callback):
    """An ``nlpsol`` iteration callback that stops the solver once Ctrl-C was pressed.

    Args:
        nx, ng, np_: the NLP's numbers of unknowns, constraint rows and parameters.
    """

    def __init__(self, nx: int, ng: int, np_: int) -> None:
        ca.Callback.__init__(self)
        self.sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": np_, "f": 1}
        self.construct("stop_on_interrupt", {})

    # CasADi's Callback interface: the solver's outputs in, one flag out

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        size = self.sizes.get(ca.nlpsol_out(i), 0)
        return ca.Sparsity.dense(size) if size else ca.Sparsity(0, 0)

    def eval(self, arg) -> list:
        return [1 if REQUESTED.is_set() else 0]
