"""What a program's declarations put on the table, as the simulator builds it (no physics
here: the parser and the campaigns read it too)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Layout:
    """What a program's declarations put on the table.

    Attributes:
        parts: Each part's name, (x, y, z) centre, size (the edge of a cube,
            metres) and feeder slot (1-based; None for a part elsewhere).
        fixtures: Each place fixture's name and top centre.
    """

    parts: tuple[tuple[str, tuple[float, float, float], float, int | None], ...]
    fixtures: tuple[tuple[str, tuple[float, float, float]], ...] = ()

    @property
    def slot_sizes(self) -> list[float]:
        """The size of the part in each feeder slot, slot 1 first."""
        return [size for _, _, size, slot in self.parts if slot is not None]
