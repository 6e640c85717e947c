"""The paper's online model (Olikkal et al. §5): a posed gesture is reconstructed by synergies learned without it.

:class:`LeaveOneOutCoders` holds one :class:`~handsyn.synergies.PostureCoder` per left-out gesture of the 28-gesture
table (fitted on first use, 12 ms each, then kept) and the coder of all 28 for frames whose gesture is not in the
table. A recogniser's names reach the table through :data:`RECOGNISED_TO_TABLE` (the shipped ``common`` model's
classes) or directly (the ASL letter rules name table gestures).
"""
from __future__ import annotations

from collections.abc import Iterable

from handsyn.synergies.gesture_table import load_gesture_table
from handsyn.synergies.posture_coder import PostureCoder
from handsyn.synergies.reconstruct import default_reconstructor

__all__ = ["RECOGNISED_TO_TABLE", "LeaveOneOutCoders"]

RECOGNISED_TO_TABLE: dict[str, str] = {
    "closed_fist": "S",      # fist, thumb across the fingers
    "open_palm": "5",        # open hand, fingers spread
    "pointing_up": "1",      # index straight up, the others in a fist
    "victory": "V",          # index and middle straight and spread
    "thumb_up": "A",         # fist with the thumb straight alongside (the hand's orientation aside)
    "thumb_down": "A",
}
"""Table gesture of each ``common`` class that has one (``i_love_you`` and ``none`` have none: all 28 are used)."""


class LeaveOneOutCoders:
    """Posture coders that leave the recognised gesture out of the synergies.

    Parameters
    ----------
    names : iterable of str
        Gesture names to prepare now (a recogniser's classes); others are prepared on first use.
    jit : bool, optional
        As :class:`PostureCoder`.
    """

    def __init__(self, names: Iterable[str] = (), jit: bool | None = None) -> None:
        self.jit = jit
        self.table = tuple(load_gesture_table())
        self.full = PostureCoder(default_reconstructor(), jit=jit)
        self._by_table: dict[str, PostureCoder] = {}
        for n in names:
            self.coder(n)

    def table_gesture(self, name: str | None) -> str | None:
        """The table gesture a recognised name stands for, or None."""
        if name is None:
            return None
        if name in self.table:
            return name
        return RECOGNISED_TO_TABLE.get(name)

    def coder(self, name: str | None) -> PostureCoder:
        """The coder for a frame recognised as ``name``: synergies without its table gesture, or all 28."""
        g = self.table_gesture(name)
        if g is None:
            return self.full
        c = self._by_table.get(g)
        if c is None:
            c = self._by_table[g] = PostureCoder(default_reconstructor(exclude=g), jit=self.jit)
        return c
