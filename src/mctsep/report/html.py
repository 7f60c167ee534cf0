"""HTML building blocks for the offline report: escaping, tables, the page shell, inline CSS/JS.

Everything a page needs is inlined (no CDN, no fonts, no network), so a run folder copied to a
laptop or attached to an issue renders the same anywhere. The JS is optional decoration: it only
writes a ``data-ready`` marker (which the browser test reads) and helps the tree viewer open
collapsed branches; with JS off the pages are still complete.
"""

from __future__ import annotations

import html
import re
from collections.abc import Iterable, Sequence

CSS = """
:root { --fg:#1d2330; --muted:#667085; --line:#d8dde6; --bg:#ffffff; --card:#f6f8fb;
  --accent:#2f6fdb; --good:#1f8a4c; --good-bg:#e3f5ea; --bad:#b42318; --bad-bg:#fdecea;
  --move-bg:#fff4cc; --move-line:#e0a800; }
* { box-sizing: border-box; }
body { margin:0; color:var(--fg); background:var(--bg);
  font:15px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",sans-serif; }
main { max-width:1180px; margin:0 auto; padding:24px 28px 64px; }
h1 { font-size:26px; margin:0 0 4px; }
h2 { font-size:20px; margin:36px 0 10px; padding-bottom:4px; border-bottom:2px solid var(--line); }
h3 { font-size:16px; margin:22px 0 8px; }
a { color:var(--accent); text-decoration:none; } a:hover { text-decoration:underline; }
.sub { color:var(--muted); margin:0 0 14px; }
nav.toc { display:flex; flex-wrap:wrap; gap:6px 14px; padding:10px 14px; background:var(--card);
  border:1px solid var(--line); border-radius:8px; margin:14px 0 8px; }
.note { color:var(--muted); background:var(--card); border-left:4px solid var(--line);
  padding:8px 12px; margin:10px 0; border-radius:0 6px 6px 0; }
.warn { color:var(--bad); background:var(--bad-bg); border-left:4px solid var(--bad);
  padding:8px 12px; margin:10px 0; border-radius:0 6px 6px 0; }
figure { margin:12px 0 20px; } figure img { max-width:100%; height:auto;
  border:1px solid var(--line); border-radius:8px; background:#fff; }
figcaption { color:var(--muted); font-size:13px; margin-top:4px; }
.scroll { overflow-x:auto; margin:8px 0 16px; }
table { border-collapse:collapse; font-size:13.5px; font-variant-numeric:tabular-nums; }
th, td { border:1px solid var(--line); padding:4px 9px; text-align:right; white-space:nowrap; }
th { background:var(--card); font-weight:600; }
td:first-child, th:first-child, td.l, th.l { text-align:left; }
td.wrap { white-space:normal; min-width:14em; }
table.marks td:not(:first-child), table.marks th:not(:first-child) { text-align:center; }
tbody tr:nth-child(even) td { background:#fafbfd; }
tr.ours td { background:#eaf1fe !important; }
.small { color:var(--muted); font-size:12px; font-weight:400; white-space:normal; }
.yes { color:var(--good); font-weight:600; } .no { color:var(--bad); }
pre { background:var(--card); border:1px solid var(--line); border-radius:6px; padding:10px;
  overflow-x:auto; font-size:12.5px; }
details.cfg > summary { cursor:pointer; color:var(--accent); }
.kv { display:grid; grid-template-columns:max-content 1fr; gap:2px 14px; font-size:14px; }
.kv dt { color:var(--muted); } .kv dd { margin:0; }
/* tree viewer */
.toolbar { position:sticky; top:0; z-index:2; background:var(--bg); padding:8px 0;
  border-bottom:1px solid var(--line); display:flex; gap:8px; flex-wrap:wrap; align-items:center; }
.toolbar button { font:inherit; font-size:13px; padding:4px 10px; border:1px solid var(--line);
  background:var(--card); border-radius:6px; cursor:pointer; }
.toolbar button:hover { border-color:var(--accent); }
.legend span { margin-right:10px; font-size:13px; }
.sw { display:inline-block; width:12px; height:12px; border-radius:3px; vertical-align:-1px;
  margin-right:4px; border:1px solid var(--line); }
ol.moves { padding-left:28px; } ol.moves li { margin:3px 0; }
ol.moves .obs { color:var(--muted); font-size:13px; }
details.node { margin:1px 0; }
.kids { margin-left:7px; padding-left:8px; border-left:1px solid var(--line); }
details.node > summary { cursor:pointer; padding:1px 4px; border-radius:4px; }
details.node > summary:hover { background:var(--card); }
details.node.move > summary { background:var(--move-bg);
  box-shadow:inset 3px 0 0 var(--move-line); }
details.node.won > summary { background:var(--good-bg); box-shadow:inset 3px 0 0 var(--good); }
details.node.lost > summary .act { color:var(--bad); }
details.node.unvisited > summary { color:var(--muted); }
details.node.flash > summary { outline:2px solid var(--accent); }
.idx { color:var(--muted); font-size:12px; margin-right:4px; }
.act { font-weight:600; font-family:ui-monospace,"DejaVu Sans Mono",monospace; font-size:13.5px; }
.m { color:var(--muted); font-size:12.5px; margin-left:8px; font-variant-numeric:tabular-nums; }
.tag { font-size:11.5px; padding:0 6px; border-radius:8px; margin-left:6px; border:1px solid; }
.tag.won { color:var(--good); border-color:var(--good); }
.tag.lost { color:var(--bad); border-color:var(--bad); }
.tag.move { color:#8a6400; border-color:var(--move-line); }
.tag.muted { color:var(--muted); border-color:var(--line); }
.body { margin:2px 0 4px 16px; font-size:13px; }
img.frame { float:right; margin:0 0 4px 8px; border:1px solid var(--line); border-radius:4px;
  image-rendering:pixelated; }
ol.moves img.frame, p.sub img.frame { float:none; vertical-align:middle; margin:2px 8px 2px 0; }
.seen { font-size:13px; color:#344054; margin:2px 0; }
.body .obs { white-space:pre-wrap; color:#344054; background:var(--card); border-radius:4px;
  padding:3px 7px; margin:2px 0; max-width:980px; }
.body details > summary { cursor:pointer; color:var(--accent); font-size:12.5px; }
.body ul, .body ol { margin:2px 0; padding-left:22px; }
.ro .r { font-variant-numeric:tabular-nums; font-weight:600; margin-right:6px; }
"""

JS = """
(function () {
  window.addEventListener('error', function (e) {
    document.body.setAttribute('data-errors', String(e.message || e));
  });
  function openTo(id) {
    var el = document.getElementById(id);
    if (!el) return;
    for (var p = el; p; p = p.parentElement) { if (p.tagName === 'DETAILS') p.open = true; }
    el.scrollIntoView({block: 'center'});
    el.classList.add('flash');
    setTimeout(function () { el.classList.remove('flash'); }, 1500);
  }
  function openAll(selector) {
    document.querySelectorAll(selector).forEach(function (d) {
      for (var p = d; p; p = p.parentElement) { if (p.tagName === 'DETAILS') p.open = true; }
    });
  }
  document.addEventListener('click', function (e) {
    var a = e.target.closest('a[href^="#n"]');
    if (a) {
      e.preventDefault();
      history.replaceState(null, '', a.getAttribute('href'));
      openTo(a.getAttribute('href').slice(1));
      return;
    }
    var b = e.target.closest('button[data-do]');
    if (!b) return;
    var what = b.getAttribute('data-do');
    if (what === 'path') openAll('details.node.move');
    if (what === 'won') openAll('details.node.won');
    if (what === 'all') document.querySelectorAll('details.node').forEach(function (d) {
      d.open = true;
    });
    if (what === 'collapse') document.querySelectorAll('details.node').forEach(function (d) {
      d.open = Number(d.getAttribute('data-depth')) < 2;
    });
  });
  window.addEventListener('DOMContentLoaded', function () {
    if (location.hash.indexOf('#n') === 0) openTo(location.hash.slice(1));
    var n = document.querySelectorAll('details.node').length;
    document.body.setAttribute('data-nodes', String(n));
    document.body.setAttribute('data-ready', '1');
  });
  window.addEventListener('load', function () {
    var broken = Array.prototype.filter.call(document.images, function (img) {
      return !(img.complete && img.naturalWidth > 0);
    });
    document.body.setAttribute('data-images', broken.length ? 'broken:' + broken.length : 'ok');
  });
})();
"""


def esc(value: object) -> str:
    return html.escape(str(value), quote=True)


def page(title: str, body: str) -> str:
    """A complete standalone HTML document."""
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        f"<title>{esc(title)}</title>\n<style>{CSS}</style>\n</head>\n"
        f"<body>\n<main>\n{body}\n</main>\n<script>{JS}</script>\n</body>\n</html>\n"
    )


def table(
    header: Sequence[str],
    rows: Iterable[Sequence[object]],
    row_classes: Sequence[str] | None = None,
    raw: bool = False,
    css: str = "",
) -> str:
    """An HTML table; cells are escaped unless ``raw`` (for cells that already hold markup)."""
    cell = (lambda v: str(v)) if raw else esc
    rows = [list(r) for r in rows]
    align = [_column_class(r[c] for r in rows if c < len(r)) for c in range(len(header))]
    out = [f"<div class=\"scroll\"><table{_cls(css)}>", "<thead><tr>"]
    out += [f"<th{_cls(align[c])}>{esc(h)}</th>" for c, h in enumerate(header)]
    out.append("</tr></thead><tbody>")
    for i, row in enumerate(rows):
        cls = row_classes[i] if row_classes and i < len(row_classes) else ""
        out.append(f"<tr class=\"{cls}\">" if cls else "<tr>")
        out += [f"<td{_cls(align[c] if c < len(align) else '')}>{cell(v)}</td>"
                for c, v in enumerate(row)]
        out.append("</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


_NUMBER = re.compile(r"^[-+]?(\d+(\.\d*)?|\.\d+)([-+]?(\d+(\.\d*)?))?%?$|^-$|^$")
_TAG = re.compile(r"<[^>]+>")


def _column_class(cells: Iterable[object]) -> str:
    """Numbers align right; a text column aligns left, and wraps when its cells are long."""
    texts = [_TAG.sub("", str(c)).strip() for c in cells]
    if all(_NUMBER.match(t) for t in texts):
        return ""
    return "l wrap" if max((len(t) for t in texts), default=0) > 28 else "l"


def _cls(name: str) -> str:
    return f" class=\"{name}\"" if name else ""


def note(text: str) -> str:
    return f"<p class=\"note\">{esc(text)}</p>"


def yes_no(flag: bool) -> str:
    """Markup for a boolean cell (use with ``table(..., raw=True)``)."""
    return "<span class=\"yes\">yes</span>" if flag else "<span class=\"no\">no</span>"


# --- the markdown that mctsep.evaluate writes, as HTML ------------------------------------

_BOLD = re.compile(r"\*\*(.+?)\*\*")


def parse_markdown_table(lines: Sequence[str]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of a pipe table (the separator row dropped)."""
    cells = [[c.strip() for c in line.strip().strip("|").split("|")] for line in lines]
    separator = len(cells) > 1 and all(c and set(c) <= set("-: ") for c in cells[1])
    return cells[0], cells[2:] if separator else cells[1:]


def markdown_to_html(text: str, row_class: dict[str, str] | None = None) -> str:
    """The subset ``mctsep.evaluate.play`` emits: paragraphs with **bold**, and pipe tables.

    ``row_class`` maps a row's first cell to a CSS class (to highlight our rows among the
    paper's). Reusing the markdown keeps the report and ``eval.md`` from ever disagreeing.
    """
    out: list[str] = []
    blocks: list[list[str]] = []
    for line in text.splitlines():
        if not line.strip():
            blocks.append([])
            continue
        if not blocks:
            blocks.append([])
        blocks[-1].append(line)
    for block in filter(None, blocks):
        if all(line.lstrip().startswith("|") for line in block):
            header, rows = parse_markdown_table(block)
            classes = [(row_class or {}).get(r[0], "") for r in rows]
            out.append(table(header, rows, classes))
        else:
            para = esc(" ".join(block))
            out.append("<p>" + _BOLD.sub(r"<strong>\1</strong>", para) + "</p>")
    return "\n".join(out)
