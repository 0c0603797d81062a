"""Pages run no injected script: every text that reaches an ``index.html`` is escaped with its
quotes, and only relative paths or http(s) addresses become links.

The browser test builds a run, a comparison and two batch folders whose inputs carry markup in
every place text can enter a page (the batch file's name, swept values, run folder names, outcome
and error messages, Markdown), opens each page in headless Chromium and reads the DOM after load:
no handler attribute, no injected element, no ``javascript:``/``data:`` link, and the title the page
set itself (every payload would set ``document.title``). Skipped, with the reason, without Chromium.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

import mm_mujoco as mm
from mm_mujoco.report.html import INDEX, _table, _verdict, markdown_html, safe_link, write_index

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed "
                                    "(bash tools/setup-gl.sh --browser)")  # fmt: skip
# autofocus and image errors fire within the virtual time budget once every compositor stage runs
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--no-first-run",
         "--disable-component-update", "--disable-sync", "--run-all-compositor-stages-before-draw",
         "--virtual-time-budget=3000"]  # fmt: skip

# What an attacker would write where text enters a page; each sets the title if it ever runs.
BREAKOUT = '[y](x"tabindex="1"autofocus="1"onfocus="document.title=1")'
IMG = "<img src=x onerror=document.title=2>"
SCRIPT = "<script>document.title=3</script>"
JS_LINK = "[click](javascript:document.title=4)"
DATA_LINK = "[click](data:text/html,<script>document.title=5</script>)"
ATTR = "\"'><svg onload=document.title=6>"
PAYLOADS = (BREAKOUT, IMG, SCRIPT, JS_LINK, DATA_LINK, ATTR)


FOCUS_TRICKS = ("autofocus", "tabindex")
KINDS = ("mm_mujoco run", "mm_mujoco compare", "mm_mujoco batch")


class _Dom(HTMLParser):
    """The elements of a page: tag names, attributes, scripts' text and the title."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.scripts: list[str] = []
        self.title = ""
        self._in: str | None = None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        self._in = tag

    def handle_endtag(self, tag):
        self._in = None

    def handle_data(self, data):
        if self._in == "script":
            self.scripts.append(data)
        elif self._in == "title":
            self.title += data


def injected(page: str) -> list[str]:
    """Everything in ``page`` that markup from the inputs could have made: handler attributes,
    injected elements, focus tricks, links to another scheme, more than the page's one script."""
    dom = _Dom(page)
    found = []
    for tag, attrs in dom.tags:
        found += [f"<{tag} {name}>" for name in attrs if name.startswith("on") or name in FOCUS_TRICKS]
        if tag in ("svg", "iframe", "object", "embed") or (tag == "img" and attrs.get("src") == "x"):
            found.append(f"<{tag}>")
        for name in ("href", "src", "poster"):
            value = (attrs.get(name) or "").strip().lower()
            if value and ":" in value.split("/")[0] and not value.startswith(("http:", "https:")):
                found.append(f"<{tag} {name}={value[:30]}>")
    if len(dom.scripts) > 1:
        found.append(f"{len(dom.scripts)} scripts")
    return found


# ---------------------------------------------------------------------------------------------
# the escaping and link rules, without a browser
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("payload", PAYLOADS)
def test_markdown_with_markup_makes_no_element_and_no_attribute(payload):
    for text in (f"# Batch summary: {payload}", f"| `{payload}` | 1 |\n|---|---|\n| {payload} | 2 |",
                 f"- **{payload}**", f"A line with {payload} in it."):  # fmt: skip
        page = markdown_html(text)
        assert injected(page) == [], page


def test_a_quote_in_a_link_target_never_leaves_the_attribute():
    page = markdown_html(BREAKOUT)
    assert "<a" not in page and "&quot;" in page  # not a link: shown as the text it is
    links = [attrs for tag, attrs in _Dom(markdown_html("[y](figures/a.png)")).tags if tag == "a"]
    assert links == [{"href": "figures/a.png"}]


@pytest.mark.parametrize(
    "url",
    ["javascript:document.title=1", "JavaScript:alert(1)", " javascript:alert(1)", "java\tscript:alert(1)",
     "\x01javascript:alert(1)", "data:text/html,x", "vbscript:x", "file:///etc/passwd", "//evil.example/x",
     "/etc/passwd", "\\\\evil.example\\x", 'x"onmouseover="alert(1)', "x'y", "a<b", "http://", "https:x"],
)  # fmt: skip
def test_links_other_than_relative_paths_and_http_are_refused(url):
    assert safe_link(url) is None
    assert "<a" not in markdown_html(f"[label]({url})")


@pytest.mark.parametrize("url", ["figures/a.png", "runs/run-0001/index.html", "a.md#part", "../b/c.json",
                                 "http://example.org/x", "HTTPS://example.org/p?q=1&r=2"])  # fmt: skip
def test_relative_paths_and_http_become_links(url):
    assert safe_link(url) == url
    links = [attrs for tag, attrs in _Dom(markdown_html(f"[label]({url})")).tags if tag == "a"]
    assert links == [{"href": url}]


def test_every_text_of_a_page_is_escaped_with_its_quotes():
    text = "\"'<i>&"
    for html in (_verdict(text, text), _table([(text, text)])):
        assert "<i>" not in html and "&quot;&#x27;&lt;i&gt;&amp;" in html


# ---------------------------------------------------------------------------------------------
# pages with markup in every input, in headless Chromium
# ---------------------------------------------------------------------------------------------


def _run_folder(parent: Path, name: str) -> Path:
    """A short ODE run into a folder named ``name``, its message replaced by markup."""
    from mm_mujoco.api import execute

    out = parent / name
    execute(mm.load_scenario(overrides=[("sim.t_max", 0.2)]), out, backend="ode", figures=False)
    summary = json.loads((out / "summary.json").read_text())
    summary["message"] = " ".join(PAYLOADS)
    summary["outcome"] = IMG  # a tampered folder: the outcome's text too
    (out / "summary.json").write_text(json.dumps(summary))
    write_index(out)
    return out


def _compare_folder(parent: Path, run: Path) -> Path:
    """A comparison folder whose report and run folder names carry markup."""
    out = parent / f"compare{IMG}"
    out.mkdir()
    (out / "fidelity.json").write_text("{}")
    lines = [f"# Fidelity: {BREAKOUT}", "", f"- **ideal**: {IMG} {JS_LINK}", "", f"## {SCRIPT}", "",
             "| run | note |", "|---|---|", f"| `{ATTR}` | {DATA_LINK} |", ""]  # fmt: skip
    (out / "fidelity.md").write_text("\n".join(lines))
    shutil.copytree(run, out / ATTR.replace("/", ""))
    write_index(out)
    return out


def _crafted_batch(parent: Path) -> Path:
    """A batch folder whose swept values, run ids, outcomes and error messages carry markup,
    written by the batch's own report code (the scenarios are never built)."""
    from mm_mujoco.batch.report import summarize, summary_markdown
    from mm_mujoco.batch.runner import expand, failed_row, load_batch

    spec = load_batch({"base": {"sim": {"t_max": 0.2}}, "sweep": {"guidance.mode": list(PAYLOADS)}})
    out = parent / f"crafted{SCRIPT.replace('/', '')}"
    tasks = expand(spec, out / "runs")
    rows = [
        failed_row(task, "error", f"OSError: {text}", 0.0) for task, text in zip(tasks, PAYLOADS, strict=True)
    ]
    (out / "runs").mkdir(parents=True)
    lines = [json.dumps(row.to_json()) for row in rows]
    lines.append(json.dumps({"run_id": IMG, "outcome": SCRIPT}))  # a run id and outcome of markup
    (out / "results.jsonl").write_text("\n".join(lines) + "\n")
    (out / "summary.md").write_text(summary_markdown(summarize(spec, tasks, rows)))
    (out / "runs" / IMG).mkdir()
    (out / "runs" / IMG / "summary.json").write_text("{}")
    write_index(out)
    return out


def _real_batch(parent: Path) -> Path:
    """``mm-mujoco batch`` on a batch file whose name is a Markdown link breaking out of href."""
    from mm_mujoco.cli import main

    batch = parent / f"{BREAKOUT}.yaml"
    batch.write_text("base: {sim: {t_max: 0.2}}\nsweep: {gains.delta: [100.0]}\nrun: {backend: ode}\n")
    out = parent / "batch"
    assert main(["batch", str(batch), "--out", str(out), "--workers", "1"]) == 0
    return out


@needs_chromium
@pytest.mark.slow
def test_pages_with_markup_in_every_input_run_no_injected_script(tmp_path):
    run = _run_folder(tmp_path, IMG)
    folders = [run, _compare_folder(tmp_path, run), _crafted_batch(tmp_path), _real_batch(tmp_path)]
    for folder in folders:
        page = (folder / INDEX).read_text()
        assert injected(page) == [], folder.name
        command = [CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--dump-dom",
                   (folder / INDEX).resolve().as_uri()]  # fmt: skip
        dom = subprocess.run(command, capture_output=True, text=True, timeout=120, check=True).stdout
        assert injected(dom) == [], (folder.name, injected(dom))
        title = _Dom(dom).title
        assert title == _Dom(page).title and title.endswith(KINDS), f"a payload ran: title {title!r}"
    assert f"Batch summary: {tmp_path / BREAKOUT}.yaml" in _text((folders[3] / INDEX).read_text())


def _text(page: str) -> str:
    import html
    import re

    return html.unescape(re.sub(r"<[^>]+>", "", page))
