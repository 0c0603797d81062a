"""``index.html``: one self-contained page per run folder, comparison and batch.

The page is built from the folder's own files only (``summary.json``, ``fidelity.json`` and
``fidelity.md``, ``summary.md``, ``results.jsonl``, figures, videos), so it can be (re)written at any
time with :func:`write_index`. It leads with the outcome, then (a run) the workspace figure (Fig. 2),
the videos (HTML5 ``<video>``, the poster as placeholder) and stills, the other figures in the
paper's order, and links to every raw file. No network assets: inline
CSS, relative links into the folder, so the folder opens in a browser and can be shared whole.
A few lines of inline script mark an image or video that fails to load (``data-state``).
"""

from __future__ import annotations

import html
import json
import os
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote, urlsplit

from mm_mujoco.runs.rundir import published_name

INDEX = "index.html"
MAX_RUN_LINKS = 200  # a batch page links at most this many run folders (the CSV has all)

_CSS = """
body{font:15px/1.45 system-ui,-apple-system,'Segoe UI',sans-serif;margin:0 auto;max-width:1320px;
 padding:0 18px 40px;color:#1c1f24;background:#fafafa}
h1{font-size:1.5em;margin:18px 0 6px}h2{font-size:1.2em;margin:26px 0 8px;border-bottom:1px solid #ddd}
.verdict{font-size:1.25em;padding:12px 16px;border-radius:6px;background:#fff;border-left:8px solid #888;
 margin:10px 0 14px}.verdict b{text-transform:uppercase;letter-spacing:.03em}
table{border-collapse:collapse;background:#fff;margin:6px 0}td,th{border:1px solid #ddd;padding:3px 9px;
 text-align:left}th{background:#f0f0f0}
figure{margin:10px 0;background:#fff;padding:8px;border:1px solid #e3e3e3;border-radius:4px}
figure img{max-width:100%;height:auto;display:block}
figure video{width:100%;max-width:1280px;display:block}figcaption{color:#555;font-size:.9em}
.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(520px,1fr));gap:10px}
code{background:#eee;padding:0 3px;border-radius:3px}ul.files{columns:3}
[data-state=error]{outline:3px solid #c00}.note{color:#c00}
"""

# marks each image and video once it has loaded or failed (what a reader, and the test, can see)
_SCRIPT = """
for (const img of document.images) {
  const mark = () => img.dataset.state = img.naturalWidth > 0 ? 'loaded' : 'error';
  if (img.complete) mark(); else { img.addEventListener('load', mark); img.addEventListener('error', mark); }
}
for (const video of document.querySelectorAll('video')) {
  video.dataset.state = video.readyState >= 1 ? 'loaded' : 'loading';
  video.addEventListener('loadedmetadata', () => video.dataset.state = 'loaded');
  video.querySelector('source').addEventListener('error', () => video.dataset.state = 'error');
}
"""

_BULLET = re.compile(r"^\s*([-*]|\d+\.)\s")
_OUTCOME_COLOURS = {"reached": "#2a9d4a", "stalled": "#d08a00", "timeout": "#7a7a7a"}
_FAILURE_COLOUR = "#c0392b"


def folder_kind(folder: Path) -> str:
    """``run``, ``compare``, ``batch`` or ``tune``, from the files the folder holds."""
    if (folder / "tune.json").is_file():
        return "tune"
    if (folder / "fidelity.json").is_file():
        return "compare"
    if (folder / "results.jsonl").is_file() or (folder / "batch.json").is_file():
        return "batch"
    if (folder / "summary.json").is_file():
        return "run"
    raise ValueError(f"{folder}: not a run, comparison or batch folder (no summary.json)")


def write_index(folder: str | Path) -> Path:
    """Write ``folder/index.html`` for whatever the folder holds; returns its path."""
    folder = Path(folder)
    kind = folder_kind(folder)
    bodies = {"run": _run_body, "compare": _compare_body, "batch": _batch_body, "tune": _tune_body}
    body = bodies[kind](folder)
    page = _page(f"{published_name(folder)} — mm_mujoco {kind}", body + _files_section(folder))
    tmp = folder / f".{INDEX}.part"
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(folder / INDEX)
    return folder / INDEX


# ---------------------------------------------------------------------------------------------
# pieces
# ---------------------------------------------------------------------------------------------


def _page(title: str, body: str) -> str:
    return (
        f'<!doctype html>\n<html lang="en"><head><meta charset="utf-8">\n'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head>\n<body>\n{body}\n"
        f"<script>{_SCRIPT}</script>\n</body></html>\n"
    )


def _href(path: Path, folder: Path) -> str:
    """A relative link to ``path`` (inside ``folder``), URL-escaped."""
    return html.escape(quote(path.relative_to(folder).as_posix()), quote=True)


def _inside(path: Path, folder: Path) -> bool:
    """Whether ``path`` lies in ``folder`` (a name read from a file may say ``../`` or ``/``)."""
    try:
        return Path(os.path.realpath(path)).is_relative_to(os.path.realpath(folder))
    except (OSError, ValueError):
        return False


def _verdict(outcome: str, message: str) -> str:
    colour = _OUTCOME_COLOURS.get(outcome, _FAILURE_COLOUR)
    return (
        f'<p class="verdict" id="outcome" style="border-left-color:{colour}">'
        f"<b>{html.escape(outcome)}</b> — {html.escape(message)}</p>"
    )


def _table(rows: Iterable[tuple[str, Any]]) -> str:
    cells = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(_fmt(v))}</td></tr>" for k, v in rows)
    return f"<table>{cells}</table>"


def _fmt(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_fmt(v)}" for k, v in value.items())
    return str(value)


def _figure(path: Path, folder: Path, caption: str | None = None) -> str:
    caption = path.relative_to(folder).as_posix() if caption is None else caption
    return (
        f'<figure><img src="{_href(path, folder)}" alt="{html.escape(caption)}" loading="eager">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def _figures_section(folder: Path, title: str = "Figures", order: Sequence[str] = (),
                     captions: dict[str, str] | None = None, skip: Sequence[str] = ()) -> str:  # fmt: skip
    """The PNGs of ``figures/`` but ``skip``: those named in ``order`` first, in its order, then
    the rest by name."""
    pngs = sorted((folder / "figures").glob("*.png")) if (folder / "figures").is_dir() else []
    pngs = [p for p in pngs if p.name not in skip]
    rank = {name: k for k, name in enumerate(order)}
    pngs.sort(key=lambda p: (rank.get(p.name, len(rank)), p.name))
    if not pngs:
        return ""
    captions = captions or {}
    figures = "".join(_figure(p, folder, captions.get(p.name)) for p in pngs)
    return f"<h2>{title}</h2><div class=grid>" + figures + "</div>"


def _paper_figures() -> tuple[list[str], dict[str, str]]:
    """A run's figure files in the paper's order (Fig. 2 first) and their captions."""
    from mm_mujoco.report.plots import FIGURE_FILES, STEERING_FILE

    captions = {name: f"Fig. {k + 2}: figures/{name}" for k, name in enumerate(FIGURE_FILES)}
    return [*FIGURE_FILES, STEERING_FILE], captions


def _video(folder: Path, name: str, info: dict[str, Any]) -> str:
    poster = folder / str(info.get("poster", "poster.png"))
    poster_attr = f' poster="{_href(poster, folder)}"' if poster.is_file() and _inside(poster, folder) else ""
    what = ", ".join(
        str(x)
        for x in (
            info.get("layout"),
            "+".join(info.get("cameras") or []),
            "x".join(map(str, info.get("size") or [])),
            f"{info['frames']} frames" if "frames" in info else None,
        )
        if x
    )
    src = _href(folder / name, folder)
    return (
        f'<figure><video controls preload="metadata"{poster_attr}>'
        f'<source src="{src}" type="video/mp4"></video>'
        f"<figcaption>{html.escape(name)}{': ' + html.escape(what) if what else ''}</figcaption></figure>"
    )


def _videos_section(folder: Path, summary: dict[str, Any]) -> str:
    listed = summary.get("videos") or {}
    names = sorted(
        {*listed, *(p.name for p in folder.glob("video*.mp4"))}, key=lambda n: (n != "video.mp4", n)
    )
    videos = [_video(folder, n, listed.get(n, {})) for n in names
              if (folder / n).is_file() and _inside(folder / n, folder)]  # fmt: skip
    stills = (
        [_figure(folder / "keyframes.png", folder, "keyframes.png: the path with robot snapshots")]
        if (folder / "keyframes.png").is_file()
        else []
    )
    if not videos and not stills:
        return ""
    return "<h2>Video</h2>" + "".join(videos) + "".join(stills)


def _files_section(folder: Path) -> str:
    files = sorted(p for p in folder.rglob("*") if p.is_file() and not _hidden(p, folder) and p.name != INDEX)
    shown = [p for p in files if len(p.relative_to(folder).parts) <= 2][:400]
    items = "".join(
        f'<li><a href="{_href(p, folder)}">{html.escape(p.relative_to(folder).as_posix())}</a> '
        f"({_size(p.stat().st_size)})</li>"
        for p in shown
    )
    more = (
        f"<p>… and {len(files) - len(shown)} more files in sub-folders.</p>"
        if len(files) > len(shown)
        else ""
    )
    return f'<h2>Raw files</h2><ul class="files">{items}</ul>{more}'


def _hidden(path: Path, folder: Path) -> bool:
    return any(part.startswith(".") for part in path.relative_to(folder).parts)


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024  # type: ignore[assignment]
    return ""


def markdown_html(text: str) -> str:
    """The Markdown subset the reports use: headings, paragraphs, lists, pipe tables, ``code``,
    **bold**, links. Anything else is shown as text (escaped)."""
    out: list[str] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        if not line.strip():
            i += 1
        elif line.startswith("#"):
            level = min(len(line) - len(line.lstrip("#")) + 1, 4)
            out.append(f"<h{level}>{_inline(line.lstrip('#').strip())}</h{level}>")
            i += 1
        elif line.lstrip().startswith("|"):
            block, i = _take(lines, i, lambda s: s.lstrip().startswith("|"))
            out.append(_md_table(block))
        elif re.match(r"\s*([-*]|\d+\.)\s", line):
            block, i = _take(
                lines, i, lambda s: bool(re.match(r"\s*([-*]|\d+\.)\s", s)) or s.startswith("  ")
            )
            items = re.split(r"\n(?=\s*(?:[-*]|\d+\.)\s)", "\n".join(block))
            out.append("<ul>" + "".join(f"<li>{_inline(_BULLET.sub('', it))}</li>" for it in items) + "</ul>")
        else:
            block, i = _take(lines, i, lambda s: bool(s.strip()) and not s.startswith(("#", "|")))
            out.append(f"<p>{_inline(' '.join(block))}</p>")
    return "\n".join(out)


def _take(lines: Sequence[str], i: int, keep: Any) -> tuple[list[str], int]:
    block = [lines[i]]
    i += 1
    while i < len(lines) and keep(lines[i]):
        block.append(lines[i])
        i += 1
    return block, i


def _md_table(block: Sequence[str]) -> str:
    rows = [[c.strip() for c in row.strip().strip("|").split("|")] for row in block]
    rows = [r for r in rows if not all(re.fullmatch(r":?-{2,}:?", c) for c in r if c)]
    if not rows:
        return ""
    head = "".join(f"<th>{_inline(c)}</th>" for c in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in rows[1:])
    return f"<table><tr>{head}</tr>{body}</table>"


def _inline(text: str) -> str:
    """One line of Markdown as HTML: escaped first (quotes included, so no text leaves an
    attribute), then code, bold, italics and the links :func:`safe_link` allows."""
    text = html.escape(text, quote=True)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    text = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", text)
    text = re.sub(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])", r"<i>\1</i>", text)
    return re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", _link, text)


def _link(match: re.Match[str]) -> str:
    label, escaped_url = match.group(1), match.group(2)
    url = safe_link(html.unescape(escaped_url))
    if url is None:
        return match.group(0)  # shown as the text it is
    return f'<a href="{html.escape(url, quote=True)}">{label}</a>'


_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
_UNSAFE_IN_URL = re.compile(r"[\x00-\x20\x7f\"'<>`\\]")


def safe_link(url: str) -> str | None:
    """``url`` if a page may link it, else None: an ``http(s)://`` address or a relative path
    (no scheme, not starting with ``/``); never ``javascript:``, ``data:`` or any other scheme.
    Quotes, angle brackets, backslashes, spaces and control characters are refused outright
    (browsers drop some of them while parsing a scheme)."""
    if not url or _UNSAFE_IN_URL.search(url):
        return None
    if _SCHEME.match(url):
        parts = urlsplit(url)
        return url if parts.scheme.lower() in ("http", "https") and parts.netloc else None
    if url.startswith("/"):  # an absolute path, or //host (another site, any scheme)
        return None
    return url


# ---------------------------------------------------------------------------------------------
# the three kinds of folder
# ---------------------------------------------------------------------------------------------


def _run_body(folder: Path) -> str:
    summary = json.loads((folder / "summary.json").read_text())
    backend = summary.get("backend", "?")
    platform = summary.get("platform")
    title = f"{published_name(folder)}: {backend}" + (f" ({platform})" if platform else "")
    numbers = [
        ("outcome", summary.get("outcome")),
        ("final time [s]", summary.get("t_final")),
        ("final distance to the target centre [m]", summary.get("final_distance")),
        ("links n", summary.get("n_links")),
        ("random seed", summary.get("random_seed")),
        ("samples", summary.get("samples")),
        *_wall_rows(summary),
        ("smallest avoidance value per family", summary.get("min_avoidance")),
    ]
    order, captions = _paper_figures()
    workspace = folder / "figures" / order[0]
    lead = _figure(workspace, folder, captions[order[0]]) if workspace.is_file() else ""
    return (
        f"<h1>{html.escape(title)}</h1>"
        + _verdict(str(summary.get("outcome")), str(summary.get("message", "")))
        + _table(numbers)
        + (f"<h2>Workspace</h2>{lead}" if lead else "")
        + _videos_section(folder, summary)
        + _figures_section(folder, order=order, captions=captions, skip=order[:1])
    )


def _wall_rows(summary: dict[str, Any]) -> list[tuple[str, Any]]:
    """The run's wall time, split into start-up and simulation where the summary has the split."""
    if "simulation_wall_s" not in summary:
        return [("wall time, start-up included [s]", summary.get("wall_time_s"))]
    return [("start-up wall time: model, numba compilation [s]", summary.get("startup_wall_s")),
            ("simulation wall time [s]", summary.get("simulation_wall_s"))]  # fmt: skip


def _sub_index_links(folder: Path, names: Iterable[str]) -> str:
    items = []
    for name in names:
        sub = folder / name
        target = sub / INDEX if (sub / INDEX).is_file() else sub / "summary.json"
        if target.is_file():
            items.append(f'<li><a href="{_href(target, folder)}">{html.escape(name)}</a></li>')
    return "<ul>" + "".join(items) + "</ul>" if items else ""


def _compare_body(folder: Path) -> str:
    md = folder / "fidelity.md"
    text = md.read_text(encoding="utf-8") if md.is_file() else ""
    runs = sorted(p.name for p in folder.iterdir() if p.is_dir() and (p / "summary.json").is_file())
    return (
        f"<h1>{html.escape(published_name(folder))}: MuJoCo against the ideal ODE model</h1>"
        + _compare_verdicts(text) + markdown_html(_drop_section(_drop_title(text), "Figures"))
        + _figures_section(folder)
        + ("<h2>Runs</h2>" + _sub_index_links(folder, runs) if runs else "")
    )  # fmt: skip


def _compare_verdicts(markdown: str) -> str:
    """The verdict lines fidelity.md opens with (``- **platform**: ...``), as the page's lead."""
    lines = []
    for line in markdown.splitlines()[1:]:
        if line.startswith("- **"):
            lines.append(f"<li>{_inline(line[2:])}</li>")
        elif lines or (line.strip() and not line.startswith("- ")):
            break
    return f'<ul class="verdict" id="outcome">{"".join(lines)}</ul>' if lines else ""


def _drop_title(markdown: str) -> str:
    """fidelity.md without its title and verdict lines (the page shows them above)."""
    lines = markdown.splitlines()
    k = 1
    while k < len(lines) and (not lines[k].strip() or lines[k].startswith("- **")):
        k += 1
    return "\n".join(lines[k:])


def _drop_section(markdown: str, heading: str) -> str:
    """``markdown`` without its ``## heading`` list (the page shows that part itself)."""
    lines = markdown.splitlines()
    if f"## {heading}" not in lines:
        return markdown
    start = lines.index(f"## {heading}")
    end = next((k for k in range(start + 1, len(lines)) if lines[k].strip() and not _BULLET.match(lines[k])),
               len(lines))  # fmt: skip
    return "\n".join(lines[:start] + lines[end:])


def _batch_body(folder: Path) -> str:
    md = folder / "summary.md"
    report = markdown_html(md.read_text(encoding="utf-8")) if md.is_file() else ""
    rows = _batch_rows(folder)
    counts: dict[str, int] = {}
    for row in rows:
        counts[str(row.get("outcome"))] = counts.get(str(row.get("outcome")), 0) + 1
    headline = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
    verdict = (
        f'<p class="verdict" id="outcome"><b>{len(rows)} runs</b> — {html.escape(headline)}</p>'
        if rows
        else ""
    )
    links = "".join(_run_link(folder, row) for row in rows[:MAX_RUN_LINKS])
    return (
        f"<h1>{html.escape(published_name(folder))}: batch</h1>"
        + verdict
        + report
        + _figures_section(folder)
        + (f"<h2>Runs</h2><ul class=files>{links}</ul>" if links else "")
    )


def _tune_body(folder: Path) -> str:
    """A tune: its summary (chosen and bundled settings, held-out table, importances), the Pareto
    figure, and links to the held-out batches' pages."""
    md = folder / "summary.md"
    report = markdown_html(md.read_text(encoding="utf-8")) if md.is_file() else ""
    pareto = folder / "pareto.png"
    figure = _figure(pareto, folder, "arrival rate against median time to target") if pareto.is_file() else ""
    batches = [sub / INDEX for sub in sorted(folder.iterdir()) if (sub / INDEX).is_file()]
    links = "".join(f'<li><a href="{_href(page, folder)}">{html.escape(page.parent.name)}</a></li>'
                    for page in batches)  # fmt: skip
    return (
        f"<h1>{html.escape(published_name(folder))}: tune</h1>"
        + figure
        + report
        + (f"<h2>Held-out batches</h2><ul>{links}</ul>" if links else "")
    )


def _run_link(folder: Path, row: dict[str, Any]) -> str:
    """A batch run's line: its page (or summary.json) and its outcome; empty without a folder."""
    run = folder / "runs" / str(row.get("run_id"))
    target = run / INDEX if (run / INDEX).is_file() else run / "summary.json"
    if not target.is_file() or not _inside(target, folder):
        return ""
    return (
        f'<li><a href="{_href(target, folder)}">{html.escape(str(row["run_id"]))}</a>: '
        f"{html.escape(str(row.get('outcome')))}</li>"
    )


def _batch_rows(folder: Path) -> list[dict[str, Any]]:
    path = folder / "results.jsonl"
    if not path.is_file():
        return []
    rows: dict[str, dict[str, Any]] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:  # a torn last line: the batch itself redoes that run
            continue
        if isinstance(row, dict) and "run_id" in row:
            rows[str(row["run_id"])] = row
    return [rows[k] for k in sorted(rows)]
