"""``DIR/report.html``: the tables as HTML tables, the plots embedded, links to clips."""

from __future__ import annotations

import base64
from pathlib import Path

from rarl_safe.experiments.html_report import markdown_to_html, write_html_report

PNG = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk+M9QDwADhgGAWjR"
                       "9"
                       "awAAAABJRU5ErkJggg==")
TABLE = """# Table 3: overall

Built by `rarl-safe report`; reference **mappo (shield off)**.

## Safety

| method | shield | collisions / episode |
|---|---|---|
| drarl | on | 0 [0, 0] |
| mappo | off | 3 <4> |
"""


def test_markdown_tables_become_html_tables() -> None:
    page = markdown_to_html(TABLE)
    assert "<h2>Table 3: overall</h2>" in page and "<h3>Safety</h3>" in page
    assert "<b>mappo (shield off)</b>" in page and "<code>rarl-safe report</code>" in page
    assert "<th>collisions / episode</th>" in page
    assert "<td>drarl</td><td>on</td><td>0 [0, 0]</td>" in page
    assert "3 &lt;4&gt;" in page and "---" not in page


def test_page_embeds_plots_and_links_clips(tmp_path: Path) -> None:
    (tmp_path / "tables").mkdir()
    (tmp_path / "tables" / "table3_overall.md").write_text(TABLE)
    (tmp_path / "plots").mkdir()
    (tmp_path / "plots" / "frontier.png").write_bytes(PNG)
    (tmp_path / "clips").mkdir()
    (tmp_path / "clips" / "int.gif").write_bytes(b"GIF89a")
    page = write_html_report(tmp_path).read_text()
    assert page.startswith("<!DOCTYPE html>")
    assert f"data:image/png;base64,{base64.b64encode(PNG).decode()}" in page
    assert 'href="clips/int.gif"' in page and 'href="#table3_overall"' in page
    assert "src=\"plots/" not in page  # self-contained: no file references for the plots
