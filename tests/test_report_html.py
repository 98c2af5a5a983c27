"""The comparison report: statistics against scipy, rebuilt from the stores alone, and the HTML
page checked in a real browser (headless Chromium: every image loaded, no console error).

Chromium comes from Debian's ``chromium`` package, which ``.ci/run`` installs; without it the
browser tests are skipped with a message saying how to install it, and fail under CI (a report
nobody opened is not a tested report; see tests/requirements.py).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.stats import mannwhitneyu

from gesp_evo.analysis.html import markdown_to_html
from gesp_evo.analysis.stats import mann_whitney, median_iqr, pointwise_pvalues
from gesp_evo.cli import main
from tests.requirements import require_program

ROOT = Path(__file__).resolve().parents[1]
SUITES = ROOT / "configs" / "suites"

#: the quickstart suite at a budget of seconds, on two jobs as the README runs it
QUICK = ["--jobs", "2", "--set", "budget.steps=2500", "--set", "task.reeval_t_max=200",
         "--set", "learner.population=4", "--gif-frames", "40"]
#: the tests sharing the quickstart suite's run run on one pytest-xdist worker (it runs once)
QUICKSTART_RUN = pytest.mark.xdist_group("quickstart")


# -- statistics ------------------------------------------------------------------------------
A = [24.1, 25.3, 23.9, 26.0, 24.8, 25.1, 23.2, 24.4]
B = [22.0, 23.1, 24.0, 22.7, 21.9, 23.3, 22.5, 24.2]


def test_mann_whitney_is_scipys_two_sided_test_and_handles_degenerate_samples():
    assert mann_whitney(A, B) == pytest.approx(mannwhitneyu(A, B, alternative="two-sided").pvalue)
    # exact null distribution by hand: 3 vs 3 fully separated -> 2 of C(6,3)=20 orderings
    assert mann_whitney([1, 2, 3], [4, 5, 6]) == pytest.approx(2 / 20)
    assert mann_whitney([1.0, 1.0], [1.0, 1.0]) == 1.0  # scipy would warn and return NaN
    assert math.isnan(mann_whitney([1.0], [2.0, 3.0]))
    assert mann_whitney(A + [math.nan], B) == mann_whitney(A, B)  # runs with no value left out


def test_pointwise_pvalues_are_scipys_column_by_column():
    rng = np.random.Generator(np.random.PCG64(7))
    a = rng.normal(0.0, 1.0, size=(9, 5))
    b = rng.normal(0.0, 1.0, size=(11, 5))
    b[:, 3] += 3.0  # one clearly different point
    p = pointwise_pvalues(a, b)
    want = [mannwhitneyu(a[:, j], b[:, j], alternative="two-sided").pvalue for j in range(5)]
    assert np.allclose(p, want)
    assert p[3] < 0.01 and (np.delete(p, 3) > 0.01).all()
    with pytest.raises(ValueError):
        pointwise_pvalues(a, b[:, :4])


def test_median_iqr_uses_the_usual_quartiles():
    assert median_iqr([1, 2, 3, 4, 5]) == "3 [2, 4]"
    assert median_iqr(B, ".3f") == (f"{np.median(B):.3f} [{np.percentile(B, 25):.3f}, "
                                    f"{np.percentile(B, 75):.3f}]")
    assert median_iqr([math.nan]) == "n/a"


def test_markdown_to_html_embeds_images_and_keeps_tables(tmp_path):
    (tmp_path / "a.png").write_bytes(b"\x89PNG fake")
    page = markdown_to_html("# T\n\n| x | y |\n|---|---|\n| 1 `c` | 2 |\n\n![pic](a.png)\n"
                            "\n``` arm / gesp\nk: 1\n```\n", tmp_path)
    assert "<th>x</th>" in page and "<td>1 <code>c</code></td>" in page
    assert 'src="data:image/png;base64,' in page and "a.png" not in page
    assert "<details><summary>arm / gesp</summary><pre>k: 1</pre></details>" in page


# -- reports rebuilt from stores -------------------------------------------------------------
def _images(report: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(report.iterdir())
            if p.suffix in (".png", ".gif")}


@pytest.fixture(scope="module")
def quickstart(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("qs") / "qs"
    assert main(["compare", str(SUITES / "quickstart.yaml"), "--out", str(out), "--quiet",
                 *QUICK]) == 0
    return out


@pytest.fixture(scope="module")
def arena(tmp_path_factory) -> Path:
    """The arena suite (both arenas, Standard vs GESP), two seeds at a tiny budget."""
    tmp = tmp_path_factory.mktemp("arena")
    suite = yaml.safe_load((SUITES / "arena_stoppers.yaml").read_text())
    suite["base"] = str((SUITES / suite["base"]).resolve())
    suite["seeds"] = [0, 1]
    path = tmp / "arena.yaml"
    path.write_text(yaml.safe_dump(suite))
    out = tmp / "arena"
    assert main(["compare", str(path), "--out", str(out), "--quiet", "--set",
                 "budget.steps=1500", "--set", "task.t_max=100"]) == 0
    return out


@pytest.mark.slow
@QUICKSTART_RUN
def test_quickstart_suite_reports_every_encoding(quickstart):
    md = (quickstart / "report" / "report.md").read_text()
    for enc in ("lsystem", "direct", "cppn"):
        assert f"### {enc}" in md
    for stopper in ("standard", "problem_specific", "gesp_simple"):
        # two runs per arm; at this tiny budget a first generation may overshoot, and says so
        assert re.search(rf"\| {stopper}( \(over budget\))? \| 2 \|", md), stopper
    # the GESP arm runs the simple rule, and its config says so
    assert re.search(r"``` lsystem / gesp_simple \(seeds 2, 3\)\n(.+\n)*?  rule: simple\n", md)
    # under each table, in words: two seeds per arm cannot tell the arms apart
    assert md.count("2 seeds per arm cannot tell these arms apart: the smallest p they allow is "
                    "0.33 (exact two-sided Mann-Whitney), so a p here says nothing either way. "
                    "Run 4 seeds per arm for p < 0.05 (5 for `*`, p < 0.01).") == 3
    # --gif-frames 40: the first 40 of each creature's 4,800 frames, in real time
    assert "standard (its first 40 of 4,800 frames at 1x): ![best of standard]" in md
    page = (quickstart / "report" / "report.html").read_text()
    assert "2 seeds per arm cannot tell these arms apart" in page


@pytest.mark.slow
@QUICKSTART_RUN
def test_every_plot_is_rebuilt_from_the_stores_alone(quickstart, tmp_path):
    """A fresh process with nothing but the run directories writes the same report, and
    drawing the pictures in one process (``report``'s default) gives the bytes that the two
    processes of the suite's ``--jobs 2`` drew."""
    first = quickstart / "report"
    md = (first / "report.md").read_text()
    again = tmp_path / "again"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-m", "gesp_evo.cli", "report", str(quickstart), "--out",
                        str(again), "--gif-frames", "40"], env=env, capture_output=True,
                       text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (again / "report.md").read_text() == md
    assert _images(again) == _images(first)
    names = set(_images(first))
    assert {"attainment.png", "final_boxplots.png"} <= names
    assert len([n for n in names if n.endswith(".gif")]) == 9  # 3 encodings x 3 stoppers
    for enc in ("lsystem", "direct", "cppn"):
        assert f"### {enc}" in md
    assert md.count("``` ") == 9  # one config per arm


# -- the browser -----------------------------------------------------------------------------
PROBE = """<script>
window.__errs = [];
window.addEventListener('error', function (e) {
  var t = e.target;
  window.__errs.push(t && t.tagName ? 'failed to load ' + t.tagName : String(e.message));
}, true);
var _ce = console.error;
console.error = function () { window.__errs.push('console.error'); _ce.apply(console, arguments); };
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var pre = document.createElement('pre');
  pre.id = 'probe';
  pre.textContent = JSON.stringify({errors: window.__errs, images: imgs.map(function (i) {
    return {alt: i.alt, complete: i.complete, w: i.naturalWidth, h: i.naturalHeight}; })});
  document.body.appendChild(pre);
});
</script>"""

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--enable-logging=stderr", "--v=0"]


def chromium() -> str:
    return require_program("chromium", "chromium-browser", "google-chrome",
                           hint="headless Chromium checks the HTML report: "
                                "apt-get install chromium; .ci/run does")


@pytest.fixture(scope="module")
def browser() -> str:
    """Asked for before the suites the browser tests open, so a missing browser skips them
    without running the suites first."""
    return chromium()


def browse(page: Path, tmp: Path, *args: str) -> subprocess.CompletedProcess:
    profile = tmp / f"profile{len(list(tmp.glob('profile*')))}"
    return subprocess.run([chromium(), *FLAGS, f"--user-data-dir={profile}", *args,
                           page.as_uri()], capture_output=True, text=True, timeout=240)


def check_in_browser(report: Path, tmp: Path) -> tuple[list[dict], Path]:
    page = report / "report.html"
    html = page.read_text()
    assert "http://" not in html and "https://" not in html  # nothing to fetch
    probe = report / "_probe.html"  # beside the page, so it resolves exactly as the page does
    probe.write_text(html.replace("</head>", PROBE + "</head>", 1))
    try:
        r = browse(probe, tmp, "--virtual-time-budget=15000", "--dump-dom")
    finally:
        probe.unlink()
    assert r.returncode == 0, r.stderr[-2000:]
    start = r.stdout.index('<pre id="probe">') + len('<pre id="probe">')
    result = json.loads(r.stdout[start:r.stdout.index("</pre>", start)].replace("&quot;", '"')
                        .replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">"))
    assert result["errors"] == []
    console = [x for x in r.stderr.splitlines() if ":CONSOLE" in x]
    assert console == [], console  # the page runs no script of its own: any message is an error
    shot = tmp / f"{report.parent.name}_screenshot.png"
    r = browse(page, tmp, "--hide-scrollbars", "--window-size=1280,2600", f"--screenshot={shot}")
    assert r.returncode == 0 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    with Image.open(shot) as im:
        assert im.size == (1280, 2600)
        assert len(np.unique(np.asarray(im.convert("L").resize((64, 128))))) > 8  # not blank
    return result["images"], shot


@pytest.mark.slow
@QUICKSTART_RUN
def test_the_quickstart_report_renders_in_chromium_with_every_image(browser, quickstart, tmp_path):
    images, _shot = check_in_browser(quickstart / "report", tmp_path)
    assert len(images) == 2 + 9  # attainment, box plots, one GIF per arm
    assert all(i["complete"] and i["w"] > 0 and i["h"] > 0 for i in images), images
    assert {i["alt"] for i in images} >= {"attainment", "final best"}


@pytest.mark.slow
def test_the_arena_report_renders_in_chromium_with_trajectories(browser, arena, tmp_path):
    report = arena / "report"
    images, _shot = check_in_browser(report, tmp_path)
    assert len(images) == 2 + 4  # attainment, box plots, a trajectory per arena and stopper
    assert all(i["complete"] and i["w"] > 0 and i["h"] > 0 for i in images), images
    md = (report / "report.md").read_text()
    for arena_name in ("obstacles", "hard_race"):
        assert f"### {arena_name}" in md
    assert len(list(report.glob("best_*.png"))) == 4


def test_pointwise_pvalues_equal_the_one_column_test_with_ties_gaps_and_small_samples():
    """The batched computation picks, column by column, what ``mann_whitney`` would: exact
    for small untied samples, asymptotic with ties, 1 for constant columns, NaN-runs dropped."""
    rng = np.random.Generator(np.random.PCG64(11))
    for n_a, n_b in ((2, 2), (3, 5), (9, 11)):
        a = rng.integers(0, 4, size=(n_a, 40)).astype(float)  # many ties
        b = rng.normal(1.0, 1.0, size=(n_b, 40))
        b[:, :10] = np.round(b[:, :10])
        a[:, 5] = b[:, 5] = 2.0  # a constant column
        a[0, 7] = math.nan  # a run without a value at one point
        got = pointwise_pvalues(a, b)
        want = [mann_whitney(list(a[:, j]), list(b[:, j])) for j in range(40)]
        np.testing.assert_array_equal(got, want)
