"""The demo's reproduction report: report.md, and report.html with images embedded."""
from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from simcar.output.atomic import atomic_write_text


def markdown_to_html(md: str, base_dir: Path, title: str) -> str:
    """HTML for the subset of Markdown the report uses: headings, tables, images, links, paragraphs.

    `![alt](fig.png)` embeds the PNG; `![alt](clip.mp4)` is a <video controls> of the file beside the report."""
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
           "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.45}"
           "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px}"
           "th{background:#eee}img{max-width:100%}code{background:#f4f4f4}</style></head><body>"]
    lines = md.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append(lines[i])
                i += 1
            out.append(_table(rows))
            continue
        m = re.match(r"^(#+) (.*)", line)
        if m:
            level = len(m.group(1))
            out.append(f"<h{level}>{_inline(m.group(2), base_dir)}</h{level}>")
        elif line.strip():
            out.append(f"<p>{_inline(line, base_dir)}</p>")
        i += 1
    out.append("</body></html>")
    return "\n".join(out)


def _cells(row: str) -> list[str]:
    return [c.strip() for c in re.split(r"(?<!\\)\|", row.strip().strip("|"))]


def _table(rows: list[str]) -> str:
    head = _cells(rows[0])
    body = [r for r in rows[2:]]
    s = "<table><tr>" + "".join(f"<th>{html.escape(c.replace(chr(92), ''))}</th>" for c in head) + "</tr>"
    for r in body:
        s += "<tr>" + "".join(f"<td>{html.escape(c.replace(chr(92), ''))}</td>" for c in _cells(r)) + "</tr>"
    return s + "</table>"


def _inline(text: str, base_dir: Path) -> str:
    def image(m: re.Match) -> str:
        path = base_dir / m.group(2)
        if path.suffix.lower() == ".png" and path.is_file():
            data = base64.b64encode(path.read_bytes()).decode()
            return f"<img alt='{html.escape(m.group(1))}' src='data:image/png;base64,{data}'>"
        if path.suffix.lower() == ".mp4" and path.is_file():   # beside the report, played in place
            return (f"<video controls preload='metadata' style='max-width:100%' title='{html.escape(m.group(1))}' "
                    f"src='{html.escape(m.group(2))}'></video>")
        return html.escape(m.group(0))
    parts = re.split(r"(!\[[^\]]*\]\([^)]*\))", text)
    out = []
    for part in parts:
        m = re.fullmatch(r"!\[([^\]]*)\]\(([^)]*)\)", part)
        if m:
            out.append(image(m))
            continue
        esc = html.escape(part)
        esc = re.sub(r"\[([^\]]+)\]\(([^)]+)\)", r"<a href='\2'>\1</a>", esc)
        esc = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", esc)
        esc = re.sub(r"`([^`]+)`", r"<code>\1</code>", esc)
        out.append(esc)
    return "".join(out)


def write_report(out_dir: Path, markdown: str, title: str) -> tuple[Path, Path]:
    md_path = atomic_write_text(out_dir / "report.md", markdown)
    html_path = atomic_write_text(out_dir / "report.html", markdown_to_html(markdown, out_dir, title))
    return md_path, html_path
