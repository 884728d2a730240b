"""One self-contained HTML page of a comparison directory: ``DIR/report.html``.

Written by ``rarl-safe report`` (and ``compare``) after the tables and plots: every table of
``DIR/tables/*.md`` as an HTML table, every ``DIR/plots/*.png`` embedded (base64, so the
page can be mailed or opened anywhere on its own), and links, relative to the page, to any
animation (``.gif``, ``.mp4``) found under DIR (``rarl-safe render``). The page reads only
files that already exist; it computes nothing.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from rarl_safe.experiments._io import write_text_atomic

CLIP_SUFFIXES = (".gif", ".mp4")
STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
table { border-collapse: collapse; margin: 0.6em 0 1.4em; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 3px 7px; text-align: right; white-space: nowrap; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
tr:nth-child(even) td { background: #fafafa; }
.scroll { overflow-x: auto; } img { max-width: 100%; border: 1px solid #ddd; }
code { background: #f4f4f4; padding: 0 3px; } figure { margin: 1em 0 2em; }
"""


def _inline(text: str) -> str:
    """Markdown's **bold** and `code` on escaped text."""
    out = html.escape(text)
    out = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", out)


def markdown_to_html(text: str, level_offset: int = 1) -> str:
    """The Markdown the report writes (headings, paragraphs, pipe tables) as HTML; headings
    move down ``level_offset`` levels (the page has its own title)."""
    out: list[str] = []
    table: list[list[str]] = []

    def flush_table() -> None:
        if not table:
            return
        head, *body = table
        out.append('<div class="scroll"><table><tr>' + "".join(
            f"<th>{_inline(c)}</th>" for c in head) + "</tr>")
        out.extend("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>"
                   for row in body)
        out.append("</table></div>")
        table.clear()

    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("|"):
            cells = [c.strip() for c in stripped.strip("|").split("|")]
            if not all(re.fullmatch(r":?-+:?", c) for c in cells):
                table.append(cells)
            continue
        flush_table()
        heading = re.match(r"(#+)\s+(.*)", stripped)
        if heading:
            level = min(len(heading.group(1)) + level_offset, 6)
            out.append(f"<h{level}>{_inline(heading.group(2))}</h{level}>")
        elif stripped:
            out.append(f"<p>{_inline(stripped)}</p>")
    flush_table()
    return "\n".join(out)


def _figure(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    name = html.escape(path.name)
    return (f'<figure><img alt="{name}" src="data:image/png;base64,{data}">'
            f"<figcaption>{name}</figcaption></figure>")


def write_html_report(out_dir: Path, title: str = "") -> Path:
    """Write ``out_dir/report.html`` (module docstring); returns its path."""
    out_dir = Path(out_dir)
    parts = [f"<h1>{html.escape(title or f'rarl-safe report: {out_dir.name}')}</h1>"]
    tables = sorted((out_dir / "tables").glob("*.md"))
    plots = sorted((out_dir / "plots").glob("*.png"))
    clips = sorted(p for p in out_dir.rglob("*") if p.suffix.lower() in CLIP_SUFFIXES)
    contents = [f'<a href="#{t.stem}">{html.escape(t.stem)}</a>' for t in tables]
    contents += ['<a href="#plots">plots</a>'] if plots else []
    contents += ['<a href="#clips">clips</a>'] if clips else []
    parts.append("<p>" + " &middot; ".join(contents) + "</p>")
    for t in tables:
        parts.append(f'<section id="{t.stem}">{markdown_to_html(t.read_text())}</section>')
    if plots:
        parts.append('<section id="plots"><h2>Plots</h2>'
                     + "".join(_figure(p) for p in plots) + "</section>")
    if clips:
        links = "".join(f'<li><a href="{html.escape(p.relative_to(out_dir).as_posix())}">'
                        f"{html.escape(p.relative_to(out_dir).as_posix())}</a></li>"
                        for p in clips)
        parts.append(f'<section id="clips"><h2>Clips</h2><ul>{links}</ul></section>')
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title or out_dir.name)}</title><style>{STYLE}</style>"
            "</head><body>\n" + "\n".join(parts) + "\n</body></html>\n")
    path = out_dir / "report.html"
    write_text_atomic(path, page)
    return path
