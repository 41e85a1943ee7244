"""Time labels of a plane figure, placed so that no two overlap.

A :class:`Label` says what it labels — a box in data units (a formation's extent, an obstacle's body) — and
the sides it prefers. :func:`place_labels` puts the labels in order, each at the first place (a side of its
box, at a growing distance) where its text, as the figure renders it, overlaps no label placed before and
stays inside the axes; near its box, places that cover none of the drawn bodies (``avoid``) come first,
and a label that must go farther gets a leader line. A label that has no such place is left out: a figure
never shows two labels on top of each other.

The text's size is in points and the plane in metres, so the placement holds for the figure's layout at
the time it is made: call it once the figure has its final size (:func:`~clusterspace.viz.scene.place_legend`
settles it). The labels take no part in the layout.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Literal

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Annotation, Text
from matplotlib.transforms import Bbox

from clusterspace.viz.style import root_figure

__all__ = ["NEAR", "Box", "Label", "place_labels"]

#: A box in data units (m): ``(x0, y0, x1, y1)``.
Box = tuple[float, float, float, float]
#: Font size (pt) of the time labels.
LABEL_SIZE = 6.5
Across = Literal["left", "center", "right"]
Along = Literal["bottom", "center", "top"]
#: A place round a box: the point of the box a label hangs from (fractions of its width and height), the
#: direction it moves out in, and its alignment.
Side = tuple[tuple[float, float], tuple[float, float], Across, Along]
#: Where a label may go round its box.
SIDES: dict[str, Side] = {
    "above": ((0.5, 1.0), (0.0, 1.0), "center", "bottom"),
    "below": ((0.5, 0.0), (0.0, -1.0), "center", "top"),
    "right": ((1.0, 0.5), (1.0, 0.0), "left", "center"),
    "left": ((0.0, 0.5), (-1.0, 0.0), "right", "center"),
    "above right": ((1.0, 1.0), (0.7, 0.7), "left", "bottom"),
    "above left": ((0.0, 1.0), (-0.7, 0.7), "right", "bottom"),
    "below right": ((1.0, 0.0), (0.7, -0.7), "left", "top"),
    "below left": ((0.0, 0.0), (-0.7, -0.7), "right", "top"),
}
#: Distances (pt) from the box tried in turn, each on every side.
_DISTANCES = (2.0, 7.0, 14.0, 24.0)
#: Labels at most this far (pt) from their box need no leader line.
NEAR = 7.0
#: Room (pt) kept between two labels: more than their backgrounds' padding.
_GAP = 1.5
#: The background of a label: it stays readable over the lines it lies on.
_BACKGROUND = {"boxstyle": "square,pad=0.1", "facecolor": "white", "edgecolor": "none", "alpha": 0.7}


@dataclasses.dataclass(frozen=True)
class Label:
    """A label ``text`` of the box ``box`` (m), in ``color`` (``italic`` or upright), with gid ``gid``,
    trying ``sides`` (keys of :data:`SIDES`) in order, then the others."""

    text: str
    box: Box
    color: str
    gid: str
    sides: tuple[str, ...] = ("above", "below")
    italic: bool = False


def place_labels(ax: Axes, labels: Sequence[Label], avoid: Sequence[Box] = ()) -> list[Annotation]:
    """Draw ``labels`` in ``ax``, in order, where none overlaps another (see the module's docstring);
    ``avoid``: boxes (m) of what a label should rather not cover. A label placed farther than
    :data:`NEAR` points from its box gets a thin leader line to it. Returns the labels drawn (gid of each
    its :attr:`Label.gid`)."""
    fig = root_figure(ax)
    if fig.canvas is None or not hasattr(fig.canvas, "get_renderer"):
        FigureCanvasAgg(fig)
    fig.draw_without_rendering()            # the layout the labels are placed in
    renderer = fig.canvas.get_renderer()    # type: ignore[attr-defined]
    frame = ax.get_window_extent(renderer)
    covered = [Bbox(ax.transData.transform([(x0, y0), (x1, y1)])) for x0, y0, x1, y1 in avoid]
    placed: list[Bbox] = []
    drawn: list[Annotation] = []
    for label in labels:
        style = {"fontsize": LABEL_SIZE, "color": label.color, "zorder": 7.0, "gid": label.gid,
                 "fontstyle": "italic" if label.italic else "normal", "bbox": _BACKGROUND,
                 "textcoords": "offset points", "annotation_clip": False}
        scratch = ax.annotate(label.text, (0.0, 0.0), xytext=(0.0, 0.0), **style)  # type: ignore[arg-type]
        where = _place(scratch, label, renderer, frame, placed, covered, fig.dpi / 72.0)
        scratch.remove()
        if where is None:
            continue
        (anchor, offset, ha, va), box = where
        leader = ({"arrowstyle": "-", "color": label.color, "linewidth": 0.4, "shrinkA": 0.0, "shrinkB": 0.0}
                  if max(map(abs, offset)) > NEAR else None)
        text = ax.annotate(label.text, anchor, xytext=offset, ha=ha, va=va, arrowprops=leader,
                           **style)  # type: ignore[arg-type]
        text.set_in_layout(False)
        placed.append(box)
        drawn.append(text)
    return drawn


Place = tuple[tuple[float, float], tuple[float, float], Across, Along]


def _place(text: Annotation, label: Label, renderer: object, frame: Bbox, placed: Sequence[Bbox],
           covered: Sequence[Bbox], points: float) -> tuple[Place, Bbox] | None:
    """The first place for ``label`` (``text`` moved there to measure it) that overlaps nothing in
    ``placed`` and lies in ``frame``: among the near distances (up to :data:`NEAR`), one that covers
    nothing in ``covered`` first, else the first near one; then the same among the far distances. The
    place and the text's box there (display units), or None."""
    sides = [*label.sides, *(side for side in SIDES if side not in label.sides)]
    x0, y0, x1, y1 = label.box
    for distances in ([d for d in _DISTANCES if d <= NEAR], [d for d in _DISTANCES if d > NEAR]):
        fallback: tuple[Place, Bbox] | None = None
        for distance in distances:
            for side in sides:
                (fx, fy), (dx, dy), ha, va = SIDES[side]
                place: Place = ((x0 + fx * (x1 - x0), y0 + fy * (y1 - y0)), (dx * distance, dy * distance),
                                ha, va)
                box = _moved(text, place, renderer)
                if not _inside(box, frame) or any(_overlap(box, other, _GAP * points) for other in placed):
                    continue
                if not any(_overlap(box, body, 0.0) for body in covered):
                    return place, box
                fallback = fallback or (place, box)
        if fallback is not None:
            return fallback
    return None


def _moved(text: Annotation, place: Place, renderer: object) -> Bbox:
    """Put ``text`` at ``place`` (its anchor in m, its offset in pt, its alignment); the box of its text
    (display units)."""
    anchor, offset, ha, va = place
    text.xy = anchor
    text.xyann = offset
    text.set_horizontalalignment(ha)
    text.set_verticalalignment(va)
    text.update_positions(renderer)   # type: ignore[arg-type]
    return Text.get_window_extent(text, renderer)   # type: ignore[arg-type]   # the text, not its leader


def _inside(box: Bbox, frame: Bbox) -> bool:
    return bool(box.x0 >= frame.x0 and box.x1 <= frame.x1 and box.y0 >= frame.y0 and box.y1 <= frame.y1)


def _overlap(a: Bbox, b: Bbox, gap: float) -> bool:
    """Whether ``a`` and ``b`` come closer than ``gap`` (display units)."""
    return bool(a.x0 < b.x1 + gap and b.x0 < a.x1 + gap and a.y0 < b.y1 + gap and b.y0 < a.y1 + gap)
