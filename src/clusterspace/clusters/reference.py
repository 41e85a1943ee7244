"""The reference of the built-in clusters' variables: the Markdown tables of ``docs/clusters.md``, made from
the definitions themselves (their variables, units, meanings and robot counts; for ``polygon``, the
pattern its variables follow for n robots).

``python -m clusterspace.clusters.reference`` prints them; ``tests/docs/test_docs_clusters.py`` fails while
the page holds anything else between its markers.
"""

from __future__ import annotations

from clusterspace.clusters import FIXED, cluster, polygon
from clusterspace.clusters.definition import ClusterDefinition

__all__ = ["markdown"]


def _table(rows: list[tuple[str, str, str]]) -> list[str]:
    return ["| variable | unit | meaning |", "|---|---|---|",
            *(f"| {name} | {unit} | {meaning} |" for name, unit, meaning in rows)]


def _fixed(definition: ClusterDefinition) -> list[str]:
    rows = [(f"`{v}`", u, m) for v, u, m in zip(definition.variables, definition.units, definition.meanings,
                                                 strict=True)]
    return [f"#### `{definition.name}`: {definition.n_robots} robots", "", definition.description, "",
            *_table(rows)]


def _last(offset: int) -> str:
    """The last robot of a pattern row, ``n + offset``, as the table writes it."""
    return "n" if offset == 0 else f"(n{offset:+d})"


def _polygon() -> list[str]:
    rows: list[tuple[str, str, str]] = []
    order: list[str] = []
    for row in polygon.PATTERN:
        if row.robots is None:
            rows += zip((f"`{n}`" for n in row.names), row.units, row.meanings, strict=True)
            order += row.names
            continue
        first, last = row.robots[0], _last(row.robots[1])
        span = f"i = {first} … n" + (f" − {-row.robots[1]}" if row.robots[1] else "")
        for name, unit, meaning in zip(row.names, row.units, row.meanings, strict=True):
            rows.append((f"`{name.format(i=first)}` … `{name.format(i=last)}`", unit,
                         f"{meaning.format(i='i')} ({span})"))
        order += [*(n.format(i=first) for n in row.names), "…", *(n.format(i=last) for n in row.names)]
    return [f"#### `polygon`: n robots, n ≥ {polygon.MIN_ROBOTS}", "",
            "`cluster: {name: polygon, n: 6}` in a mission file, `cs.cluster(\"polygon\", n=6)` in Python, "
            "`--cluster-name polygon --robots 6` on the command line. Its 3n variables, in order: "
            f"`{', '.join(order)}`.", "", *_table(rows)]


def markdown() -> str:
    """The tables of every built-in cluster's variables, as ``docs/clusters.md`` holds them."""
    blocks = [_fixed(cluster(name)) for name in FIXED] + [_polygon()]
    return "\n\n".join("\n".join(block) for block in blocks) + "\n"


if __name__ == "__main__":  # pragma: no cover - developer tool
    print(markdown(), end="")
