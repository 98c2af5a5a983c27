"""The t_grace sweep suite: its grid, and its report's box plots on the classic tasks."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from gesp_evo.cli import main
from gesp_evo.experiment.config import expand_suite, load_suite
from gesp_evo.experiment.registry import build_stopper
from gesp_evo.stopping import GESP, NeverStop

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "configs" / "suites" / "tgrace_sweep.yaml"


def test_the_sweep_covers_the_papers_t_grace_values_on_every_task():
    suite, base = load_suite(SWEEP)
    cells = expand_suite(suite, base, str(SWEEP))
    assert len(cells) == 3 * 5 * len(suite.seeds)
    graces: dict[str, set] = {}
    for _name, labels, cfg, _raw in cells:
        s = build_stopper(cfg.stopper, cfg.task.t_max, cfg.direction)
        g = cfg.task.t_max if isinstance(s, NeverStop) else s.t_grace
        assert isinstance(s, GESP | NeverStop)
        graces.setdefault(labels["task"], set()).add(g / cfg.task.t_max)
    for task, fractions in graces.items():
        assert sorted(fractions) == [0.0, 0.05, 0.2, 0.5, 1.0], task


@pytest.mark.slow
def test_the_sweep_report_has_a_box_plot_per_task_and_gesp_never_stops_cartpole(tmp_path):
    suite = yaml.safe_load(SWEEP.read_text())
    suite["base"] = str((SWEEP.parent / suite["base"]).resolve())
    del suite["axes"]["task"]["lsystem"]
    suite["seeds"] = [0, 1]
    suite["set"] = {"budget.steps": 3000, "reevaluate.final_episodes": 0}
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(suite))
    out = tmp_path / "sweep"
    assert main(["compare", str(path), "--out", str(out), "--quiet", "--compare", "tgrace"]) == 0
    md = (out / "report" / "report.md").read_text()
    assert "### pendulum" in md and "### cartpole" in md
    cart = md[md.index("### cartpole"):md.index("### pendulum")]
    rows = [x for x in cart.splitlines() if x.startswith("| t0") or x.startswith("| standard")]
    # the baseline first, then t_grace in increasing order (the box plots follow this order)
    assert [r.split("|")[1].strip() for r in rows] == ["standard", "t0", "t0.05", "t0.2", "t0.5"]
    # CartPole's reward is +1 per step alive: a live pole is never behind the reference
    assert all("| 0 % |" in r for r in rows), rows
    pend = md[md.index("### pendulum"):]
    t0 = next(x for x in pend.splitlines() if x.startswith("| t0 |"))
    assert "| 0 % |" not in t0  # with no grace at all GESP stops Pendulum evaluations
    assert (out / "report" / "final_boxplots.png").stat().st_size > 10_000
