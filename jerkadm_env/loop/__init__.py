"""The admittance loop, tick by tick and window by window.

One 2 ms tick over the :class:`URInterface` protocol (:mod:`.admittance_loop`),
and a whole window of ticks in one compiled call on the simulated plant (:mod:`.window`).
"""

from .admittance_loop import SPEEDJ_ACCELERATION, AdmittanceLoop, LoopLog, URInterface

__all__ = ["URInterface", "AdmittanceLoop", "LoopLog", "SPEEDJ_ACCELERATION"]
