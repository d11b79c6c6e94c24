"""A report as a list of blocks, rendered to self-contained HTML and to Markdown.

:class:`Document` collects headings, paragraphs, tables and figures (stored
as PNG bytes); :func:`render_html` gives one self-contained page (figures
inlined as data URIs) and :func:`render_markdown` its Markdown twin, whose
figures are files next to it.  Shared by the frequency-domain report and
the campaign report.

Layer: reports.  Imports only :mod:`erectctl.reports.format`.
"""

import base64
import html
import io
import re
from dataclasses import dataclass, field

from .format import format_number

__all__ = ["Document", "Heading", "Paragraph", "Table", "Figure", "render_html",
           "render_markdown", "format_number"]


@dataclass
class Heading:
    level: int
    text: str


@dataclass
class Paragraph:
    text: str


@dataclass
class Table:
    header: list
    rows: list
    caption: str = ""


@dataclass
class Figure:
    name: str
    png: bytes
    caption: str


@dataclass
class Document:
    """A report as a list of blocks, rendered to self-contained HTML and to Markdown."""

    blocks: list = field(default_factory=list)
    dpi: int = 100

    def h(self, level, text):
        self.blocks.append(Heading(level, text))

    def p(self, text):
        self.blocks.append(Paragraph(text))

    def table(self, header, rows, caption=""):
        self.blocks.append(Table(list(header), [list(r) for r in rows], caption))

    def figure(self, name, fig, caption):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=self.dpi)
        self.blocks.append(Figure(name, buf.getvalue(), caption))


def _inline_html(text):
    """Escape ``text`` and turn Markdown ``code`` and **bold** spans into HTML."""
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)


_CSS = """
body { font-family: sans-serif; max-width: 1150px; margin: 2em auto; padding: 0 1em;
       line-height: 1.45; color: #222; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em 0; font-size: 0.86em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: right; }
th { background: #eee; }
td:first-child, th:first-child { text-align: left; }
caption { caption-side: top; text-align: left; font-style: italic; padding: 0.3em 0; }
figure { margin: 1em 0 2em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-style: italic; font-size: 0.92em; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""


def render_html(doc, title):
    parts = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
             f"<title>{html.escape(title)}</title>", f"<style>{_CSS}</style>", "</head>",
             "<body>"]
    for b in doc.blocks:
        if isinstance(b, Heading):
            parts.append(f"<h{b.level}>{_inline_html(b.text)}</h{b.level}>")
        elif isinstance(b, Paragraph):
            parts.append(f"<p>{_inline_html(b.text)}</p>")
        elif isinstance(b, Table):
            parts.append("<table>")
            if b.caption:
                parts.append(f"<caption>{_inline_html(b.caption)}</caption>")
            parts.append("<tr>" + "".join(f"<th>{_inline_html(c)}</th>" for c in b.header)
                         + "</tr>")
            for row in b.rows:
                parts.append("<tr>" + "".join(f"<td>{_inline_html(str(c))}</td>" for c in row)
                             + "</tr>")
            parts.append("</table>")
        elif isinstance(b, Figure):
            data = base64.b64encode(b.png).decode("ascii")
            parts.append(f'<figure><img alt="{html.escape(b.name)}" '
                         f'src="data:image/png;base64,{data}">'
                         f"<figcaption>{_inline_html(b.caption)}</figcaption></figure>")
    parts += ["</body>", "</html>", ""]
    return "\n".join(parts)


def _md_cell(value):
    return str(value).replace("|", "\\|")


def render_markdown(doc, fig_dir_name):
    lines = []
    for b in doc.blocks:
        if isinstance(b, Heading):
            lines += ["#" * b.level + " " + b.text, ""]
        elif isinstance(b, Paragraph):
            lines += [b.text, ""]
        elif isinstance(b, Table):
            if b.caption:
                lines += [f"*{b.caption}*", ""]
            lines.append("| " + " | ".join(_md_cell(c) for c in b.header) + " |")
            lines.append("|" + "---|" * len(b.header))
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows]
            lines.append("")
        elif isinstance(b, Figure):
            lines += [f"![{b.name}]({fig_dir_name}/{b.name}.png)", "", f"*{b.caption}*", ""]
    return "\n".join(lines)
