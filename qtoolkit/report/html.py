"""The report's blocks as one self-contained HTML file (``qtoolkit report --html OUT.html``).

The same blocks as the PDF (:mod:`qtoolkit.report.render`), numbered the same way: headings get
the same section numbers, figures the same figure numbers. Figures are inline SVG (matplotlib,
under the report's figure style), formulas inline SVG from matplotlib's mathtext, and each
animation (a Drake Meshcat recording, :func:`qtoolkit.sim.animation.run_animation_html`, with its
overlay of controller, time and torque) an ``<iframe srcdoc>``, so the file needs no network, no
server and no other file.
"""

from __future__ import annotations

import html
import io
import re
from collections.abc import Sequence
from dataclasses import dataclass

from qtoolkit.report.blocks import Anchor, Block, Figure, Heading, Math, PageBreak, Table, Text, advance_numbering

__all__ = ["Animation", "HtmlRenderer", "markup_to_html"]

#: Inline tags of the blocks' reportlab mini-markup, and their HTML.
_TAGS = {"b": "b", "i": "i", "sub": "sub", "super": "sup", "sup": "sup", "br/": "br", "br": "br"}
_STYLE = """
body { font-family: "DejaVu Sans", Verdana, sans-serif; max-width: 60em; margin: 2em auto; padding: 0 1em;
       line-height: 1.45; color: #111; font-size: 15px; }
h1 { font-size: 1.5em; margin-top: 2em; border-bottom: 1px solid #ccc; } h2 { font-size: 1.2em; }
h3 { font-size: 1.05em; } .title { font-size: 2.1em; font-weight: bold; margin: 0.2em 0; }
.subtitle { font-style: italic; font-size: 1.3em; margin-bottom: 1em; }
.small, .note, .caption { font-size: 0.85em; color: #333; } .caption { text-align: center; margin: 0.3em 0 1.4em; }
.finding { margin-left: 1.2em; text-indent: -1.2em; }
.code { font-family: "DejaVu Sans Mono", monospace; font-size: 0.85em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.82em; width: 100%; }
th, td { border: 1px solid #999; padding: 2px 4px; vertical-align: top; text-align: left; }
th { background: #e8e8e8; } figure { margin: 1em 0; text-align: center; } figure svg { max-width: 100%; height: auto; }
.math { text-align: center; margin: 0.6em 0; overflow-x: auto; } .math .label { float: right; font-size: 0.85em; }
iframe { width: 100%; height: 28em; border: 1px solid #ccc; }
nav li { list-style: none; } nav ul { padding-left: 1.2em; }
"""


@dataclass(frozen=True)
class Animation:
    """A Meshcat recording to embed: its title and its whole HTML page."""

    title: str
    page: str


def _plain(text: str) -> str:
    """Markup removed (for the table of contents)."""
    return html.unescape(re.sub(r"<[^<>]*>", "", text))


def markup_to_html(text: str) -> str:
    """A block's reportlab mini-markup (<b>, <i>, <sub>, <super>, <font …>, <br/>) as safe HTML,
    and links to places in the document (``<a href="#…">``); everything else is escaped, so no
    markup a section did not mean passes through."""
    parts = re.split(r"(<[^<>]*>)", text)
    out = []
    for part in parts:
        tag = re.fullmatch(r"<(/?)\s*([a-zA-Z]+/?)[^<>]*>", part)
        link = re.fullmatch(r'<a href="#([A-Za-z0-9_.:-]+)">', part)
        if link:
            out.append(f'<a href="#{link.group(1)}">')
        elif part == "</a>":
            out.append("</a>")
        elif tag and tag.group(2).lower() in _TAGS:
            closing, name = tag.group(1), _TAGS[tag.group(2).lower()]
            out.append("<br>" if name == "br" else f"<{closing}{name}>")
        elif tag and tag.group(2).lower() == "font":
            out.append("</span>" if tag.group(1) else "<span>")
        else:
            out.append(html.escape(html.unescape(part), quote=False))
    return "".join(out)


class HtmlRenderer:
    """Render a title block list, extra front blocks and titled sections to one HTML string."""

    def __init__(self, *, title: str) -> None:
        self.title = title
        self._figure_number = 0

    def render(
        self, *, front: Sequence[Block], findings: Sequence[Block] = (), after_front: Sequence[Block] = (),
        sections: Sequence[tuple[str, Sequence[Block]]], animations: Sequence[Animation] = (), footer: str = "",
    ) -> str:
        """The document, in the PDF's order: ``front`` (title), ``findings``, a table of contents,
        ``after_front`` (the summary), the sections, then the animations."""
        self._figure_number = 0
        numbering = [0]
        toc: list[tuple[int, str, str]] = []
        body = [self._blocks(front, [0], []), self._blocks(findings, [0], [])]
        rest = self._blocks(after_front, numbering, toc)
        for _title, blocks in sections:
            rest += self._blocks(blocks, numbering, toc)
        if animations:
            numbering[:] = [numbering[0] + 1]
            key = f"heading-{numbering[0]}"
            toc.append((1, f"{numbering[0]}  Animations of the runs", key))
            rest += f'<h1 id="{key}">{numbering[0]}&nbsp;&nbsp;Animations of the runs</h1>'
            rest += ("<p>Each animation is a Drake Meshcat recording of the run, played in real time "
                     "(drag to turn the view, use the controls to replay); the box at its top left names the "
                     "controller and shows the time and the torque of the frame on screen.</p>")
            for animation in animations:
                rest += (f"<h3>{html.escape(animation.title)}</h3>"
                         f'<iframe srcdoc="{html.escape(animation.page, quote=True)}" loading="lazy" '
                         f'title="{html.escape(animation.title, quote=True)}"></iframe>')
        contents = "".join(
            f'<li style="margin-left:{(level - 1) * 1.2}em"><a href="#{key}">{html.escape(text)}</a></li>'
            for level, text, key in toc
        )
        body.append(f"<nav><h1>Contents</h1><ul>{contents}</ul></nav>")
        body.append(rest)
        if footer:
            body.append(f'<p class="small">{html.escape(footer)}</p>')
        return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
                f"<title>{html.escape(self.title)}</title><style>{_STYLE}</style></head><body>"
                + "".join(body) + "</body></html>")

    def _blocks(self, blocks: Sequence[Block], numbering: list[int], toc: list[tuple[int, str, str]]) -> str:
        out: list[str] = []
        for block in blocks:
            if isinstance(block, Heading) and not block.numbered:
                out.append(f"<h{min(block.level, 3)}>{markup_to_html(block.text)}</h{min(block.level, 3)}>")
            elif isinstance(block, Heading):
                level = block.level
                number = advance_numbering(numbering, level)
                key = f"heading-{number}"
                toc.append((level, f"{number}  {_plain(block.text)}", key))
                out.append(f'<h{min(level, 3)} id="{key}">{number}&nbsp;&nbsp;{markup_to_html(block.text)}</h{min(level, 3)}>')
            elif isinstance(block, Text):
                tag = "div" if block.style in ("title", "subtitle") else "p"
                out.append(f'<{tag} class="{block.style}">{markup_to_html(block.text)}</{tag}>')
            elif isinstance(block, Table):
                out.append(self._table(block))
            elif isinstance(block, Figure):
                out.append(self._figure(block))
            elif isinstance(block, Math):
                label = f'<span class="label">{markup_to_html(block.label)}</span>' if block.label else ""
                out.append(f'<div class="math">{label}{math_svg(block.latex, block.font_size)}</div>')
            elif isinstance(block, Anchor):
                out.append(f'<a id="{html.escape(block.key, quote=True)}"></a>')
            elif isinstance(block, PageBreak):
                continue
            else:
                raise TypeError(f"unknown report block {block!r}")
        return "".join(out)

    def _table(self, block: Table) -> str:
        colours = dict(block.highlights)
        header = "".join(f"<th>{html.escape(text)}</th>" for text in block.header)
        rows = []
        for index, row in enumerate(block.rows):
            style = f' style="background:{colours[index]}"' if index in colours else ""
            rows.append(f"<tr{style}>" + "".join(f"<td>{markup_to_html(text)}</td>" for text in row) + "</tr>")
        caption = f'<p class="caption">{markup_to_html(block.caption)}</p>' if block.caption else ""
        return f"<table><thead><tr>{header}</tr></thead><tbody>{''.join(rows)}</tbody></table>{caption}"

    def _figure(self, block: Figure) -> str:
        from qtoolkit.report.figure_pdf import figure_style

        buffer = io.StringIO()
        with figure_style():
            block.figure.savefig(buffer, format="svg")
        svg = _strip_xml_prolog(buffer.getvalue())
        self._figure_number += 1
        caption = markup_to_html(block.caption)
        if block.caption and not re.match(r"\s*Figure\s+\d+", block.caption):
            caption = f"<b>Figure {self._figure_number}.</b> {caption}"
        return f'<figure>{svg}<figcaption class="caption">{caption}</figcaption></figure>'


def math_svg(latex: str, font_size: float) -> str:
    """A formula as inline SVG, laid out by matplotlib's mathtext (display-style fractions, as in the PDF)."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.mathtext import math_to_image

    buffer = io.BytesIO()
    math_to_image(f"${latex.replace(chr(92) + 'frac{', chr(92) + 'dfrac{')}$", buffer,
                  prop=FontProperties(size=font_size * 1.3), format="svg")
    return _strip_xml_prolog(buffer.getvalue().decode("utf-8"))


def _strip_xml_prolog(svg: str) -> str:
    """An SVG document's <svg> element alone (inline SVG takes no XML declaration or doctype)."""
    start = svg.find("<svg")
    return svg[start:] if start >= 0 else svg
