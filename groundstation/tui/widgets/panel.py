"""A fixed-size text panel redrawn only when what it shows changed, and then only the lines
that changed.

Textual redraws a refreshed widget line by line (its styles, border and padding, then the
screen's compositing of every widget on that screen line), at a cost per line whatever the
line holds. A tall panel whose numbers fill a third of it, refreshed whole, pays for the
blank two thirds and for the rows that did not change.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

from rich.console import RenderableType
from textual.geometry import Region
from textual.widgets import Static


class Panel(Static):
    """A ``Static`` shown through :meth:`show`."""

    def __init__(self, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self._lines: tuple[Hashable, ...] | None = None
        self._only: list[Region] = []

    def show(self, content: RenderableType, lines: Sequence[Hashable],
             line_by_line: bool = False) -> bool:
        """Show ``content``, whose content line ``i`` shows what signature ``lines[i]`` says
        (with one signature for the whole panel unless ``line_by_line``: fine for content
        whose lines may wrap or realign). Redraws only if a signature changed, and with
        ``line_by_line`` only those lines. True if anything was redrawn."""
        new = tuple(lines)
        old = self._lines
        if new == old:
            return False
        self._lines = new
        self._only = []
        if line_by_line and old is not None:
            width = self.content_size.width
            self._only = [Region(0, i, width, 1) for i in range(max(len(old), len(new)))
                          if i >= len(old) or i >= len(new) or old[i] != new[i]]
        try:
            self.update(content, layout=False)
        finally:
            self._only = []
        return True

    def refresh(self, *regions: Region, **kwargs: bool) -> Panel:  # type: ignore[override]
        """As ``Widget.refresh``; inside :meth:`show`, only the lines that changed."""
        return super().refresh(*(regions or self._only), **kwargs)
