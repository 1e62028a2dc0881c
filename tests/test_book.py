"""The book: it builds at the smoke scale with warnings as errors, and every built page
passes a look in a headless browser (Debian's chromium)."""

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def toc_files() -> list[str]:
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    files = [toc["root"]]
    for part in toc.get("parts", []):
        files += [chapter["file"] for chapter in part["chapters"]]
    return files


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("book")
    env = {**os.environ, "ERL_LITE_SCALE": "smoke", "MUJOCO_GL": "egl"}
    result = subprocess.run(
        [shutil.which("jupyter-book") or "jupyter-book", "build", str(ROOT), "--path-output", str(out), "-W", "-n", "--keep-going"],
        capture_output=True, text=True, env=env, timeout=1800,
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    return out / "_build"


def test_every_toc_entry_is_a_built_page(built):
    for file in toc_files():
        assert (built / "html" / f"{file}.html").exists(), file


def test_widgets_leave_a_static_figure(built):
    """A cell that shows a widget must come after (or hold) a figure of the default values."""
    for notebook in (built / "jupyter_execute").rglob("*.ipynb"):
        cells = [c for c in json.loads(notebook.read_text())["cells"] if c["cell_type"] == "code"]
        seen_image = False
        for cell in cells:
            kinds = {k for out in cell.get("outputs", []) for k in out.get("data", {})}
            seen_image = seen_image or "image/png" in kinds
            if "application/vnd.jupyter.widget-view+json" in kinds:
                assert seen_image, f"{notebook.name}: a widget with no static figure before it"


def dump_dom(page: Path) -> str:
    result = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={page.parent / '.chromium'}", "--virtual-time-budget=3000", "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"), reason="chromium is not installed (CI installs it)")
def test_pages_in_a_browser(built):
    assert CHROMIUM is not None, "chromium is missing: .ci/run installs Debian's chromium"
    for file in toc_files():
        dom = dump_dom(built / "html" / f"{file}.html")
        assert "<h1" in dom, f"{file}: no title"
        assert "Traceback (most recent call last)" not in dom, f"{file}: a Python traceback on the page"
        assert not re.search(r'class="[^"]*\boutput (stderr|traceback)\b', dom), f"{file}: error output on the page"
        html = (built / "html" / f"{file}.html").read_text()
        if 'class="math' in html:  # formulas are typeset by the vendored MathJax, offline
            assert "_static/mathjax/tex-svg-full.js" in html, f"{file}: MathJax is not the vendored one"
            assert not re.search(r'src="https?://[^"]*mathjax', html, re.I), f"{file}: MathJax from a CDN"
            assert "<mjx-container" in dom, f"{file}: formulas not typeset"
            assert not re.search(r'<g[^>]*data-mml-node="merror"', dom), f"{file}: a TeX error in a formula"
        if (ROOT / f"{file}.ipynb").exists():  # a chapter: it must show at least one figure
            assert re.search(r'<img[^>]+src="[^"]*\.png"', dom), f"{file}: a chapter without a figure"
