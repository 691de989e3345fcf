"""The report page: markdown (for docs) or one self-contained HTML file. ROS-free.

Both pages open with what a reader asks first: the verdict and the headline metrics in
engineering units against their limits (``summary``), what the run was (``identity``), the
sentence defining t = 0 and the path figure; then the other figures, every metric as
``metrics.json`` holds it (SI) and the topics read. With several runs the headline table adds
the change of each run against the first (absolute and relative) and every run keeps its colour
(``figures.run_color``). The HTML page embeds its figures as base64 PNG (``data:`` URLs) and uses
no script, font or stylesheet from elsewhere: it opens from disk with no server or network.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ductbot_bringup.reports.identity import FIELDS, RunIdentity
from ductbot_bringup.reports.summary import FAIL, HEADLINES, PASS, Cell, difference, limit_text

_MARK = {PASS: "✓", FAIL: "✗ FAIL", "": ""}
_CAPTIONS = {
    "path": "Driven path of each run over the reference, inside the duct walls; points: the "
            "ultrasonic wall readings.",
    "tracking_errors": "Tracking errors e_x, e_y, e_phi of Eq. (16) (paper Figs. 8, 11).",
    "velocity_errors": "Velocity errors v_r - v_x, omega_r - omega, v_c - v_x, omega_c - omega "
                       "(paper Figs. 9, 12).",
    "torques": "Motor torques: applied (solid) and requested (dotted), with the limit +-T_max "
               "(paper Fig. 7).",
    "brush": "Brush normal force F_s, Eq. (13), and arm angle theta (simulation truth).",
    "slip_icr": "Wheel slip ratios, Eq. (9), and the true and controller ICR_x, Eq. (8) "
                "(paper Fig. 10; simulation truth).",
}


@dataclass(frozen=True)
class Page:
    """Everything a report page shows; ``figures`` maps name -> (file, PNG bytes) or None."""

    names: Sequence[str]
    colors: Sequence[str]
    identities: Sequence[RunIdentity]
    cells: Sequence[Sequence[Cell]]
    verdicts: Sequence[str]
    thresholds: Mapping[str, Any]
    metrics: Sequence[Mapping[str, Any]]
    figures: Mapping[str, tuple[str, bytes] | None]
    time_note: str
    software: str
    topics: Sequence[Mapping[str, int]]


def format_value(value: Any) -> str:
    """All-metrics cell (SI): 4 significant digits, '-' for a missing metric, 'inf' / 'nan'."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else (
            "nan" if math.isnan(value) else f"{value:.4g}")
    return str(value)


def _summary_rows(page: Page) -> list[list[str]]:
    """Rows: label, limit, each run's value (+ mark), then per later run its change."""
    rows = []
    for i, h in enumerate(HEADLINES):
        row = [h.label, limit_text(h, page.thresholds.get(h.limit_key))]
        row += [f"{c[i].text} {_MARK[c[i].status]}".strip() for c in page.cells]
        for m in page.metrics[1:]:
            row += list(difference(h, m.get(h.key), page.metrics[0].get(h.key)))
        rows.append(row)
    return rows


def _summary_header(page: Page) -> list[str]:
    head = ["metric", "limit", *page.names]
    for name in page.names[1:]:
        head += [f"Δ {name}" if len(page.names) > 2 else "Δ", "Δ %"]
    return head


def _identity_rows(page: Page) -> list[list[str]]:
    return [[label, *(getattr(ident, key) for ident in page.identities)]
            for key, label in FIELDS]


def _md_table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    def cell(text: str) -> str:
        return text.replace("|", "\\|")
    return (["| " + " | ".join(cell(h) for h in head) + " |", "|" + " --- |" * len(head)]
            + ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows])


def markdown(page: Page) -> str:
    """The markdown report (figures as ``figures/<name>.png`` links)."""
    verdicts = ", ".join(f"**{n}: {v}**" for n, v in zip(page.names, page.verdicts, strict=True))
    lines = ["# ductbot run report", "", f"Verdict: {verdicts}. Report by {page.software}.", "",
             "## Summary", "", *_md_table(_summary_header(page), _summary_rows(page)), "",
             "## Run", "", *_md_table(["", *page.names], _identity_rows(page)), "",
             page.time_note, "", "## Figures", ""]
    for name, figure in page.figures.items():
        lines += [f"### {name}", "", _CAPTIONS[name], ""]
        lines += [f"![{name}]({figure[0]})" if figure else
                  "_not drawn: no run has these columns_", ""]
    lines += ["## All metrics", "",
              "SI units, as in `metrics.json`; definitions: docs/metrics.md (`-`: the bag lacks "
              "the topic the metric needs).", "",
              "| metric | " + " | ".join(page.names) + " |", "| --- |" + " --- |" * len(page.names)]
    for key in page.metrics[0]:
        lines.append(f"| `{key}` | " + " | ".join(format_value(m[key]) for m in page.metrics)
                     + " |")
    lines += ["", "## Topics read", ""]
    for name, tops in zip(page.names, page.topics, strict=True):
        listed = ", ".join(f"`{t}` ({n})" for t, n in sorted(tops.items())) or "offline series"
        lines.append(f"- **{name}**: {listed}")
    return "\n".join(lines) + "\n"


_CSS = """
*{box-sizing:border-box}
body{margin:0;font:14px/1.35 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:#1f2328}
main{max-width:1600px;margin:0 auto;padding:6px 16px 24px}
header{display:flex;flex-wrap:wrap;align-items:baseline;gap:6px 14px}
h1{font-size:19px;margin:4px 0}
h2{font-size:16px;margin:14px 0 4px}
h3{font-size:15px;margin:12px 0 2px}
.badge{font-weight:700;padding:1px 8px;border-radius:4px;color:#fff;background:#6e7781}
.badge.PASS{background:#1a7f37}.badge.FAIL{background:#cf222e}
.small{color:#57606a;font-size:12.5px}
.top{display:grid;grid-template-columns:minmax(0,1.1fr) minmax(0,1fr);gap:14px;margin-top:4px}
table{border-collapse:collapse;width:100%;font-size:13px}
th,td{padding:1px 6px;border-bottom:1px solid #d8dee4;text-align:left;vertical-align:top}
th{background:#f6f8fa;font-weight:600;overflow-wrap:anywhere}
#identity th:first-child{white-space:nowrap}#identity td{overflow-wrap:anywhere}
#identity td.path{white-space:nowrap;overflow:hidden;text-overflow:ellipsis;direction:rtl;
text-align:left;max-width:0}
td.v{text-align:right;white-space:nowrap;font-variant-numeric:tabular-nums}
td.pass{color:#1a7f37}td.fail{color:#cf222e;font-weight:600}td.differs{background:#fff8c5}
#summary td:first-child{white-space:nowrap}
.swatch{display:inline-block;width:10px;height:10px;border-radius:2px;margin-right:4px}
figure{margin:4px 0 10px}
figure img{display:block;width:100%;height:auto}
figcaption{color:#57606a;font-size:12.5px}
code{font-size:12.5px}
"""


def _swatch(name: str, color: str) -> str:
    return f'<span class="swatch" style="background:{color}"></span>{html.escape(name)}'


def _html_summary(page: Page) -> str:
    e = html.escape
    head = _summary_header(page)
    n = len(page.names)
    cols = [e(head[0]), e(head[1])]
    cols += [_swatch(name, c) for name, c in zip(page.names, page.colors, strict=True)]
    cols += [e(h) for h in head[2 + n:]]
    out = ["<table id=\"summary\"><tr>" + "".join(f"<th>{c}</th>" for c in cols) + "</tr>"]
    for i, row in enumerate(_summary_rows(page)):
        tds = [f"<td>{e(row[0])}</td>", f'<td class="v">{e(row[1])}</td>']
        tds += [f'<td class="v {c[i].status}">{e(text)}</td>'
                for c, text in zip(page.cells, row[2:2 + n], strict=True)]
        tds += [f'<td class="v">{e(text)}</td>' for text in row[2 + n:]]
        out.append("<tr>" + "".join(tds) + "</tr>")
    return "".join(out) + "</table>"





def _html_identity(page: Page) -> str:
    """Identity table; a field all runs share is one cell across the run columns."""
    e = html.escape
    n = len(page.names)
    head = "<tr><th></th>" + "".join(
        f"<th>{_swatch(name, c)}</th>" for name, c in zip(page.names, page.colors, strict=True))
    rows = [head + "</tr>"]
    for (key, _), (label, *values) in zip(FIELDS, _identity_rows(page), strict=True):
        # a long path would wrap and push the path figure off the first screen: one line,
        # cut at its start (the run's own directory names stay visible), whole in the tooltip
        cls, mark = (' class="path"', "\u200e") if key == "source" else ("", "")  # LRM: keeps
        # the path's slashes in place inside the right-to-left cell
        cells = (f'<td colspan="{n}"{cls} title="{e(values[0])}">{mark}{e(values[0])}</td>'
                 if len(set(values)) == 1 else
                 "".join(f'<td class="differs{" path" if cls else ""}" title="{e(v)}">'
                         f"{mark}{e(v)}</td>" for v in values))
        rows.append(f"<tr><th>{e(label)}</th>{cells}</tr>")
    return f'<table id="identity">{"".join(rows)}</table>'


def _html_figure(name: str, figure: tuple[str, bytes] | None) -> str:
    if figure is None:
        return f"<h3>{name}</h3><p><i>not drawn: no run has these columns</i></p>"
    data = base64.b64encode(figure[1]).decode("ascii")
    return (f'<figure id="fig-{name}"><img src="data:image/png;base64,{data}" alt="{name}">'
            f"<figcaption>{html.escape(_CAPTIONS[name])}</figcaption></figure>")


def html_page(page: Page) -> str:
    """One self-contained HTML page (figures embedded, nothing loaded from elsewhere)."""
    e = html.escape
    badges = "".join(f'<span class="badge {v.replace(" ", "_")}">{e(n)}: {e(v)}</span>'
                     for n, v in zip(page.names, page.verdicts, strict=True))
    figs = [name for name in page.figures if name != "path"]
    metrics_head = "<tr><th>metric</th>" + "".join(f"<th>{e(n)}</th>" for n in page.names) + "</tr>"
    metrics_rows = "".join(
        f"<tr><td><code>{e(key)}</code></td>"
        + "".join(f'<td class="v">{e(format_value(m[key]))}</td>' for m in page.metrics)
        + "</tr>" for key in page.metrics[0])
    topics = "".join(
        f"<li><b>{e(n)}</b> ({e(ident.source)}): "
        + (", ".join(f"{e(t)} ({c})" for t, c in sorted(tops.items())) or "offline series")
        + "</li>" for n, ident, tops in zip(page.names, page.identities, page.topics, strict=True))
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>ductbot run report: {e(', '.join(page.names))}</title>"
        f"<style>{_CSS}</style></head><body><main>"
        f'<header><h1>ductbot run report</h1>{badges}'
        f'<span class="small">report by {e(page.software)}</span></header>'
        f'<section class="top"><div><h2>Summary</h2>{_html_summary(page)}</div>'
        f"<div><h2>Run</h2>{_html_identity(page)}</div></section>"
        f'<p class="small" id="time-note">{e(page.time_note)}</p>'
        f"{_html_figure('path', page.figures['path'])}"
        "<h2>Figures</h2>" + "".join(_html_figure(n, page.figures[n]) for n in figs)
        + "<h2>All metrics</h2><p class=\"small\">SI units, as in metrics.json; definitions: "
        "docs/metrics.md (-: the bag lacks the topic the metric needs).</p>"
        f'<table id="metrics">{metrics_head}{metrics_rows}</table>'
        f"<h2>Topics read</h2><ul>{topics}</ul></main></body></html>\n")

