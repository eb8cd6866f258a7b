"""report.html: a report's Markdown as one self-contained page.

Every report of the project (the study's, a sweep's, a robustness run's) is written as report.md
beside its plots and videos. :func:`write_html` turns it into report.html in the same folder: the
Markdown rendered (tables included), each image it shows embedded as a data URI, each video it
links (``[label](name.mp4)``) embedded as a playable ``<video>`` under its label. The page needs no
server and no other file: it opens from the run folder, or anywhere it is copied to.
"""

from __future__ import annotations

import base64
import html
import pathlib
import re

import markdown

MEDIA = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".svg": "image/svg+xml",
         ".mp4": "video/mp4", ".webm": "video/webm"}
STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; max-width: 1200px; margin: 2em auto;
       padding: 0 1em; color: #1d2330; line-height: 1.45; }
h1, h2, h3 { color: #102a43; } h2 { border-bottom: 1px solid #d9e2ec; padding-bottom: .2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 1em 0; font-size: .92em; }
th, td { border: 1px solid #cbd2d9; padding: .3em .6em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
thead th { background: #f0f4f8; } tbody tr:nth-child(even) { background: #f8fafc; }
img { max-width: 100%; height: auto; display: block; margin: .6em 0; }
figure.video { display: inline-block; margin: .6em 1em .6em 0; }
figure.video video { max-width: 100%; width: 560px; background: #000; }
figure.video figcaption { font-size: .9em; color: #486581; }
code { background: #f0f4f8; padding: 0 .2em; }
.missing { color: #b42318; font-weight: bold; }
"""


def _data_uri(path: pathlib.Path) -> str:
    kind = MEDIA[path.suffix.lower()]
    return f"data:{kind};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def render_html(text: str, folder: pathlib.Path, title: str) -> tuple[str, list[str]]:
    """The page for Markdown ``text`` whose media files lie in ``folder``; also the names of media
    it refers to that are not there (shown on the page as missing)."""
    body = markdown.markdown(text, extensions=["tables", "fenced_code", "sane_lists"])
    missing: list[str] = []

    def local(ref: str) -> pathlib.Path | None:
        if re.match(r"^[a-z]+:", ref) or ref.startswith("/"):
            return None                     # a URL or an absolute path: left as it is
        path = folder / html.unescape(ref)
        return path if path.suffix.lower() in MEDIA else None

    def image(match: re.Match) -> str:
        tag, ref = match.group(0), match.group(2)
        path = local(ref)
        if path is None:
            return tag
        if not path.is_file():
            missing.append(ref)
            return f'<span class="missing">missing image: {html.escape(ref)}</span>'
        return tag.replace(match.group(1), f'src="{_data_uri(path)}"', 1)

    def video(match: re.Match) -> str:
        ref, label = match.group(1), match.group(2)
        path = local(ref)
        if path is None or MEDIA[path.suffix.lower()].split("/")[0] != "video":
            return match.group(0)
        if not path.is_file():
            missing.append(ref)
            return f'<span class="missing">missing video: {html.escape(ref)}</span>'
        return (f'<figure class="video"><video controls muted loop preload="metadata" src="{_data_uri(path)}" '
                f'title="{html.escape(ref)}"></video><figcaption>{label}</figcaption></figure>')

    body = re.sub(r'<img [^>]*?(src="([^"]+)")[^>]*>', image, body)
    body = re.sub(r'<a href="([^"]+)">(.*?)</a>', video, body)
    page = (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f'<title>{html.escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n{body}\n</body>\n</html>\n')
    return page, missing


def write_html(report_md: pathlib.Path, title: str | None = None) -> pathlib.Path:
    """report.html beside ``report_md`` (see the module's doc); returns its path."""
    report_md = pathlib.Path(report_md)
    text = report_md.read_text()
    if title is None:
        first = next((line for line in text.splitlines() if line.startswith("# ")), "# report")
        title = first[2:].strip()
    page, _ = render_html(text, report_md.parent, title)
    out = report_md.with_suffix(".html")
    out.write_text(page)
    return out


# ---- looking at the page in a real browser -----------------------------------------------------
# Debian's Chromium, headless; the flags keep it off the network (background updates, sync, QUIC:
# on a closed network their connections are refused, and nothing but loopback is to be reached)
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "headless_shell")
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--hide-scrollbars", "--mute-audio", "--virtual-time-budget=10000")


def find_chromium() -> str | None:
    """The path of a Chromium on PATH, or None."""
    import shutil  # noqa: PLC0415

    return next((found for found in map(shutil.which, CHROMIUM_NAMES) if found), None)


def _chromium(page: pathlib.Path, extra: list[str], timeout: float, chromium: str | None) -> str:
    import subprocess  # noqa: PLC0415
    import tempfile  # noqa: PLC0415

    browser = chromium or find_chromium()
    if browser is None:
        raise FileNotFoundError(f"no Chromium on PATH (looked for {', '.join(CHROMIUM_NAMES)})")
    with tempfile.TemporaryDirectory(prefix="biobiped-chromium-") as profile:
        done = subprocess.run([browser, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *extra,
                               pathlib.Path(page).resolve().as_uri()],
                              capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        raise RuntimeError(f"{browser} exited with {done.returncode}: {done.stderr[-2000:]}")
    return done.stdout


def screenshot(page: pathlib.Path, png: pathlib.Path, width: int = 1280, height: int = 3000,
               timeout: float = 120.0, chromium: str | None = None) -> pathlib.Path:
    """A screenshot of ``page`` as headless Chromium draws it, ``width`` x ``height`` pixels."""
    png = pathlib.Path(png).resolve()
    _chromium(page, [f"--window-size={width},{height}", f"--screenshot={png}"], timeout, chromium)
    if not png.is_file():
        raise RuntimeError(f"Chromium wrote no screenshot to {png}")
    return png


def dom(page: pathlib.Path, timeout: float = 120.0, chromium: str | None = None) -> str:
    """The page's DOM as headless Chromium parsed it (``--dump-dom``)."""
    return _chromium(page, ["--dump-dom"], timeout, chromium)


def embedded_media(page_html: str) -> list[tuple[str, str, bytes]]:
    """(tag, MIME type, bytes) of every data URI of an ``<img>`` or ``<video>`` in ``page_html``."""
    found = []
    for tag, kind, data in re.findall(r'<(img|video)[^>]*?src="data:([^;"]+);base64,([^"]*)"', page_html):
        found.append((tag, kind, base64.b64decode(data)))
    return found
