"""HTML for notebooks: the small tables that results show as (``_repr_html_``).

Every cell is text, escaped; no figures, no styles. Used by :class:`~workbench.design.Design`,
:class:`~workbench.verification.Verification`, :class:`~workbench.simulation.SimResult`,
:class:`~workbench.simulation.Metrics`, :class:`~workbench.study.StudyResult` and
:class:`~workbench.campaign.CampaignResult`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from html import escape

__all__ = ["html_fields", "html_table"]


def html_table(header: Sequence, rows: Iterable[Sequence], *, title: str | None = None, strong=None) -> str:
    """A table with a header row; ``title`` (already HTML) goes above it.

    ``strong(row_index, column_index)`` marks cells to set in bold (e.g. a failed check).
    """
    head = "".join(f"<th>{escape(str(h))}</th>" for h in header)
    body = []
    for i, row in enumerate(rows):
        cells = []
        for j, c in enumerate(row):
            text = escape(str(c))
            cells.append(f"<td><b>{text}</b></td>" if strong is not None and strong(i, j) else f"<td>{text}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    table = f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
    return table if title is None else f"<div>{title}{table}</div>"


def html_fields(fields: Iterable[tuple], *, caption: str | None = None) -> str:
    """A two-column table of ``(name, value)`` pairs."""
    body = "".join(f"<tr><th>{escape(str(k))}</th><td>{escape(str(v))}</td></tr>" for k, v in fields)
    cap = "" if caption is None else f"<caption>{escape(caption)}</caption>"
    return f"<table>{cap}<tbody>{body}</tbody></table>"
