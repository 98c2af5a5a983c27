"""The comparison report's page: tables, figures, the arms' pictures and configs, in one file.

``write_report`` writes ``report.md`` and, from it, ``report.html``: one page with every image
embedded (attainment against simulated steps and against evaluation wall seconds with a
significance strip, box plots of the final values, each arm's best solution, nested panels) and
each arm's config. Everything is rebuilt from the run stores alone. The numbers come from
``summary`` (panels, variants, the equal budget) and ``stats`` (Mann-Whitney), the pictures from
``figures``, ``arms`` and ``nested``.
"""

from __future__ import annotations

from pathlib import Path

from gesp_evo.analysis.figures import plot_boxes, plot_panels
from gesp_evo.analysis.runs import RunData, load_runs
from gesp_evo.analysis.summary import baseline, group_runs, summarize_panel
from gesp_evo.analysis.tables import markdown_table


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text).strip("_") or "all"


def _config_parts(panels: dict[str, dict[str, list[RunData]]]) -> list[str]:
    """Each arm's config (its first seed's, as written; seed and name are per run)."""
    import yaml

    parts = ["## Configs", ""]
    for panel, variants in panels.items():
        for name, rs in variants.items():
            r = min(rs, key=lambda x: x.seed)
            cfg = {k: v for k, v in r.config.items() if k not in ("seed", "name")}
            seeds = ", ".join(str(x.seed) for x in sorted(rs, key=lambda x: x.seed))
            parts += [f"``` {panel} / {name} (seeds {seeds})",
                      yaml.safe_dump(cfg, sort_keys=False).rstrip(), "```", ""]
    return parts


def _arm_parts(panels: dict[str, dict[str, list[RunData]]], out: Path,
               gif_frames: int | None, jobs: int = 1) -> list[str]:
    """The best solution of each arm of the flat panels (nested panels draw theirs), each
    with the words its picture comes with (a GIF: which frames, how fast).

    Each picture replays a run's best (a 2D GIF simulates and draws hundreds of frames), and
    the pictures are independent, so with ``jobs`` > 1 they are drawn in that many processes.
    """
    from gesp_evo.analysis.arms import best_picture
    from gesp_evo.analysis.nested import is_nested

    wanted: list[tuple[str, str, list[RunData], Path]] = []
    for panel, variants in panels.items():
        if all(is_nested(r) for rs in variants.values() for r in rs):
            continue
        for name, rs in variants.items():
            wanted.append((panel, name, rs, out / f"best_{_slug(panel)}__{_slug(name)}"))
    if jobs > 1 and len(wanted) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(min(jobs, len(wanted))) as pool:
            pics = list(pool.map(best_picture, [w[2] for w in wanted], [w[3] for w in wanted],
                                 [gif_frames] * len(wanted)))
    else:
        pics = [best_picture(rs, stem, frames=gif_frames) for _, _, rs, stem in wanted]
    cells: dict[str, list[str]] = {}
    for (panel, name, _, _), pic in zip(wanted, pics, strict=True):
        if pic is not None:
            words = f" ({pic[1]})" if pic[1] else ""
            cells.setdefault(panel, []).append(f"{name}{words}: ![best of {name}]({pic[0].name})")
    parts: list[str] = []
    for panel, lines in cells.items():
        parts += [f"### {panel}: the best solution of each arm (no stopping)", ""]
        for c in lines:
            parts += [c, ""]
    if parts:
        parts = ["## Best solutions", ""] + parts
    return parts


def write_report(paths: list[str | Path], out_dir: str | Path, compare: str = "stopper", *,
                 gif_frames: int | None = None, html: bool = True, jobs: int = 1) -> Path:
    """Read every run under ``paths`` and write ``report.md`` (and ``report.html`` with every
    image embedded), ``attainment.png``, ``final_boxplots.png`` and the arms' pictures to
    ``out_dir``; returns the Markdown file's path. ``gif_frames``: simulated frames of each
    2D creature's GIF (None: its whole episode, sped up to fit; ``arms.walk_gif``); ``jobs``:
    processes that draw the arms' pictures."""
    runs = load_runs(paths)
    panels = group_runs(runs, compare)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    budgets: dict[str, float] = {}
    tables = []
    for panel, variants in panels.items():
        budget, rows = summarize_panel(variants)
        budgets[panel] = budget
        tables.append(markdown_table(panel, budget, rows, baseline(variants)))
    plot_panels(panels, budgets, out / "attainment.png")
    plot_boxes(panels, budgets, out / "final_boxplots.png")
    parts = ["# gesp-evo report", "",
             f"{len(runs)} runs from {', '.join(map(str, paths))}, compared by `{compare}`.", "",
             "## Attainment", "",
             "![attainment](attainment.png)", "",
             "## Results at equal compute", "", *tables,
             "## Final best per variant", "", "![final best](final_boxplots.png)", ""]
    parts += _arm_parts(panels, out, gif_frames, jobs)
    parts += _nested_parts(panels, budgets, out, gif_frames)
    parts += _config_parts(panels)
    md = out / "report.md"
    md.write_text("\n".join(parts))
    if html:
        from gesp_evo.analysis.html import write_html

        write_html(md)
    return md


def _nested_parts(panels: dict[str, dict[str, list[RunData]]], budgets: dict[str, float],
                  out: Path, gif_frames: int | None = None) -> list[str]:
    """For the nested arms of each panel (all of whose runs are nested): the body-stopper
    panel, a fan of learning curves per arm and a GIF of each arm's best body."""
    from gesp_evo.analysis.nested import best_body_gif, is_nested, nested_table, plot_learning_fans

    parts: list[str] = []
    for panel, variants in panels.items():
        nested = {k: rs for k, rs in variants.items() if all(is_nested(r) for r in rs)}
        if not nested:
            continue
        slug = panel.replace("/", "-").replace(" ", "_")
        parts += [nested_table(panel, nested, budgets[panel])]
        fan = out / f"learning_curves_{slug}.png"
        plot_learning_fans(nested, fan)
        parts += [f"![learning curves]({fan.name})", ""]
        for label, runs in nested.items():
            pic = best_body_gif(runs, out / f"best_{slug}_{label}.gif", frames=gif_frames)
            if pic is not None:
                words = f" ({pic[1]})" if pic[1] else ""
                parts += [f"Best body, {label}{words}: ![best body]({pic[0].name})", ""]
    return ["## Nested runs", "", *parts] if parts else []
