"""Named slots of a state array: a layout built at import from the slots' names and sizes.

The compiled code keeps its state in one float64 array; each slot's offset is a plain ``int`` module
constant, which numba takes as a compile-time global.  :class:`Slots` hands those offsets out in the order
the slots are added, so a layout is a list of names and sizes and no offset is added up by hand::

    layout = Slots()
    E_MASS = layout.add("mass")
    RING = layout.add("ring", 6 * RING_LEN)
    STATE_SIZE = layout.size
"""

from __future__ import annotations


class Slots:
    """A layout under construction: :meth:`add` reserves the next ``n`` slots under a name."""

    def __init__(self) -> None:
        self.size = 0
        self.names: dict[str, tuple[int, int]] = {}

    def add(self, name: str, n: int = 1) -> int:
        """Reserve ``n`` (≥ 1) slots called ``name``; returns the offset of the first."""
        if name in self.names:
            raise ValueError(f"slot {name!r} is already in the layout")
        if n < 1:
            raise ValueError(f"slot {name!r}: size must be at least 1, got {n}")
        off = self.size
        self.names[name] = (off, n)
        self.size += n
        return off

    def span(self, name: str) -> tuple[int, int]:
        """``(start, stop)`` of a slot, for slicing."""
        off, n = self.names[name]
        return off, off + n
