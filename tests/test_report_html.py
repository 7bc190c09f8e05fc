"""The HTML version of the report (qtoolkit.report.html): the same blocks, self-contained, safe."""

from __future__ import annotations

import re

import matplotlib.pyplot as plt
import pytest

from qtoolkit.report.blocks import Anchor, Figure, Heading, Math, Table, Text
from qtoolkit.report.html import Animation, HtmlRenderer, markup_to_html


def test_markup_keeps_the_blocks_tags_and_escapes_everything_else() -> None:
    assert markup_to_html("<b>bold</b> x<sub>1</sub> 10<super>3</super>") == "<b>bold</b> x<sub>1</sub> 10<sup>3</sup>"
    assert markup_to_html("<script>alert(1)</script> a < b & c") == "&lt;script&gt;alert(1)&lt;/script&gt; a &lt; b &amp; c"
    assert markup_to_html("&nbsp;&lt;") == "\xa0&lt;"
    # Links to places in the document pass; links elsewhere do not.
    assert markup_to_html('page <a href="#claim-eq6">12</a>') == 'page <a href="#claim-eq6">12</a>'
    assert "&lt;a href" in markup_to_html('<a href="https://example.org">x</a>')


def test_document_numbers_headings_and_figures_like_the_pdf_and_needs_no_other_file() -> None:
    figure, axes = plt.subplots()
    axes.plot([0, 1], [1, 0])
    blocks = [Heading("Findings", numbered=False), Heading("First"), Anchor("here"), Text("x = <i>1</i>"), Math(r"\frac{a}{b} = \zeta", label="(1)"),
              Table(header=("a", "b"), rows=(("1", "<b>2</b>"),), highlights=((0, "#e3f4e3"),), caption="A table."),
              Heading("Sub", level=2), Figure(figure, caption="A line."), Heading("Second"),
              Figure(figure, caption="Another.")]
    page = HtmlRenderer(title="T").render(front=[Text("Report", "title")], sections=[("s", blocks)],
                                          animations=[Animation("run 1", "<html><body>meshcat</body></html>")])
    plt.close(figure)
    assert "<h1>Findings</h1>" in page
    assert '<h1 id="heading-1">1&nbsp;&nbsp;First</h1>' in page
    assert '<h2 id="heading-1.1">1.1&nbsp;&nbsp;Sub</h2>' in page
    assert "<b>Figure 1.</b> A line." in page and "<b>Figure 2.</b> Another." in page
    assert page.count("<svg") >= 3  # two figures and the formula, inline
    assert 'id="here"' in page and 'style="background:#e3f4e3"' in page
    assert "3&nbsp;&nbsp;Animations of the runs" in page and "srcdoc=\"&lt;html&gt;" in page
    # Self-contained: no script, image or stylesheet fetched from elsewhere.
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", page)


def test_an_animation_keeps_its_overlay_of_controller_time_and_torque_inside_the_report() -> None:
    """The animation's page travels whole in the iframe's srcdoc: unescaped, it is the page again,
    with its overlay box and the script that follows the player's time."""
    import html

    from qtoolkit.sim.animation import OVERLAY_ID, overlay_html

    overlay = overlay_html(title="quotient (unwrapped angles; k = 10, 1, 1, 1) on table1", times=[0.0, 0.5],
                           torques=[-3.5e4, 12.0], frames_per_second=2.0)
    animation_page = f"<html><body><div id='meshcat-pane'></div>{overlay}</body></html>"
    page = HtmlRenderer(title="T").render(front=[], sections=[], animations=[Animation("run 1", animation_page)])
    source = re.search(r'<iframe srcdoc="([^"]*)"', page).group(1)
    assert html.unescape(source) == animation_page
    assert f'id="{OVERLAY_ID}"' in html.unescape(source) and "<script>" not in page.replace(source, "")
    assert "names the controller and shows the time and the torque" in page


@pytest.mark.slow
def test_report_html_is_written_with_the_pdf_and_its_page_links_resolve(tmp_path) -> None:
    """build_report(html=…) on three quick sections (the eigenvalue findings name the paper file's
    claims, so its section comes too): one self-contained file, every in-page link lands."""
    from qtoolkit.report import registry
    from qtoolkit.report.builder import build_report

    sections = [section for section in registry.SECTIONS if section.key in {"conventions", "paper_claims", "eigenvalues"}]
    result = build_report(tmp_path / "r.pdf", quick=True, sections=sections, html=tmp_path / "r.html",
                          progress=lambda _line: None)
    page = (tmp_path / "r.html").read_text(encoding="utf-8")
    assert result.path.is_file() and "<h1>Findings</h1>" in page and "Summary of claims" in page
    targets = set(re.findall(r'href="#([^"]+)"', page))
    ids = set(re.findall(r'id="([^"]+)"', page))
    assert targets and targets <= ids
    assert "Animations of the runs" not in page  # the paper's runs were not among the sections


@pytest.mark.parametrize(("name", "message"), [("r.txt", "--html must end in .html"), ("r.pdf", "--html must end in .html")])
def test_a_bad_html_path_is_one_line_before_any_work(tmp_path, name: str, message: str, cli_in_process) -> None:
    import subprocess
    import sys

    arguments = ["report", "--quick", "--out", str(tmp_path / "r.pdf"), "--html", str(tmp_path / name)]
    if name == "r.txt":  # through a real process, as a user runs it; the other case through ``main`` here
        completed = subprocess.run([sys.executable, "-m", "qtoolkit", *arguments], capture_output=True, text=True,
                                   timeout=120)
    else:
        completed = cli_in_process(*arguments)
    assert completed.returncode == 2
    assert completed.stderr.strip().splitlines() == [f"qtoolkit report: error: {message}: {tmp_path / name}"]
    assert not any(tmp_path.iterdir())
