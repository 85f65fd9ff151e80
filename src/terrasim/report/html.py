"""The pieces of a self-contained HTML page: every picture and video inside it as a data: URI, one inline style
sheet, no script and no link to anything outside the file (it opens offline, mailed or copied anywhere)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; padding: 0 1em; color: #222; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 1.6em; }
p.lead { color: #555; margin-top: 0; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ddd; padding: 0.25em 0.6em; text-align: left; }
td.number { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f3f3f3; position: sticky; top: 0; }
div.scroll { max-height: 40em; overflow: auto; }
img, video { max-width: 100%; height: auto; display: block; margin: 0.6em 0; }
figure { margin: 0.8em 0; } figcaption { color: #555; font-size: 0.9em; }
p.notice { background: #fff4d6; border-left: 4px solid #e0a800; padding: 0.4em 0.8em; }
p.status-ok { border-left: 4px solid #2e8b57; padding-left: 0.6em; }
p.status-bad { border-left: 4px solid #c0392b; padding-left: 0.6em; }
pre { background: #f7f7f7; padding: 0.8em; overflow: auto; }
details summary { cursor: pointer; }
"""


def text(value) -> str:
    return html.escape(str(value), quote=True)


def data_uri(content: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(content).decode('ascii')}"


def png(content: bytes | Path, alt: str, caption: str = "") -> str:
    """A PNG (bytes or a file) as an <img>, in a figure with its caption."""
    content = Path(content).read_bytes() if isinstance(content, Path) else content
    return figure(f'<img alt="{text(alt)}" src="{data_uri(content, "image/png")}">', caption)


def video(path: Path, caption: str) -> str:
    """An MP4 (H.264) in a <video controls> element; the type lets a browser without H.264 say so."""
    source = data_uri(Path(path).read_bytes(), "video/mp4")
    return figure(f'<video controls preload="auto" muted playsinline src="{source}"></video>', caption)


def figure(content: str, caption: str = "") -> str:
    return f"<figure>{content}{f'<figcaption>{text(caption)}</figcaption>' if caption else ''}</figure>"


def notice(message: str) -> str:
    return f'<p class="notice">{text(message)}</p>'


def paragraph(message: str, css: str = "") -> str:
    attribute = f' class="{css}"' if css else ""
    return f"<p{attribute}>{text(message)}</p>"


def collapsible(title: str, body: str, *, open_: bool = False) -> str:
    """A <details> block: closed by default, the title always shown."""
    return f"<details{' open' if open_ else ''}><summary>{text(title)}</summary>{body}</details>"


def preformatted(content: str) -> str:
    return f"<pre>{text(content)}</pre>"


def table(header: list[str] | None, rows: list[list], *, scroll: bool = False) -> str:
    """An HTML table (no header row where ``header`` is None); numbers right-aligned to 4 significant digits, None
    and NaN as an empty cell."""
    head = "<thead><tr>" + "".join(f"<th>{text(name)}</th>" for name in header) + "</tr></thead>" if header else ""
    body = "".join("<tr>" + "".join(_cell(value) for value in row) + "</tr>" for row in rows)
    out = f"<table>{head}<tbody>{body}</tbody></table>"
    return f'<div class="scroll">{out}</div>' if scroll else out


def _cell(value) -> str:
    import math
    import numbers

    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "<td></td>"
    if isinstance(value, bool):
        return f"<td>{'yes' if value else 'no'}</td>"
    if isinstance(value, numbers.Integral):
        return f'<td class="number">{value}</td>'
    if isinstance(value, numbers.Real):
        return f'<td class="number">{float(value):.4g}</td>'
    return f"<td>{text(value)}</td>"


def section(title: str, *parts: str) -> str:
    return f"<section><h2>{text(title)}</h2>{''.join(parts)}</section>"


def page(title: str, lead: str, sections: list[str]) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{text(title)}</title>"
            f"<style>{STYLE}</style></head><body><h1>{text(title)}</h1><p class=\"lead\">{text(lead)}</p>"
            + "".join(sections) + "</body></html>\n")
