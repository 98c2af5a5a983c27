"""The ``gesp-evo`` command line: run, compare, report, shadow, resume, replay, arena, schema.

User mistakes (bad config, missing file, bad override) print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

from gesp_evo.errors import ConfigError, GespEvoError, StoreError


class _Interrupted(Exception):
    """Ctrl-C in a run whose store exists: the message says what resume will do."""


def _overrides(items: list[str] | None) -> dict:
    from gesp_evo.experiment.config import parse_override

    return dict(parse_override(i) for i in items or [])


def cmd_run(args: argparse.Namespace) -> None:
    from gesp_evo.experiment.config import load_experiment
    from gesp_evo.experiment.runner import run_experiment

    overrides = _overrides(args.set)
    if args.workers is not None:
        overrides.update({"executor.type": "process", "executor.workers": args.workers})
    cfg, raw = load_experiment(args.config, overrides)
    extra = [m for m in args.plugin if m not in cfg.plugins]
    if extra:  # recorded in the run's config, so a resume imports them too
        cfg, raw = load_experiment(args.config, {**overrides, "plugins": [*cfg.plugins, *extra]})
    out = Path(args.out) if args.out else Path("runs") / cfg.name
    s = _interruptible(out, lambda: run_experiment(cfg, out, raw=raw, progress=not args.quiet))
    print(f"run finished: {s.evaluations} evaluations, {s.steps} simulated steps, "
          f"best eligible f = {s.best_fitness}, {s.wall_seconds:.1f} s")
    if s.speculative_steps:
        print(f"speculative workers simulated {s.speculative_steps} steps more (cut tails and "
              "re-runs; not counted, the store is the sequential run's)")
    for line in _audit_lines(cfg, out, s):
        print(line)
    if s.stop_reason:
        print(f"run ended early: {s.stop_reason} (errors in the store's evaluations.error)")
    print(f"store: {out / 'run.db'}")


def _audit_lines(cfg: Any, out: Path, s: Any) -> list[str]:
    """The false-stop audits' rates and regrets, and their steps (outside the run's count):
    the body audit's and the inner audit's, each when the run has it."""
    from gesp_evo.analysis.audit import false_stop_rate
    from gesp_evo.experiment.store import Store

    nested = cfg.nested
    lines = []
    with Store.open(out) as store:
        if nested is not None and nested.audit is not None:
            summary = false_stop_rate(store.audits(), cfg.direction)
            lines.append(f"{summary.line()}; {s.audit_steps} audit steps, not counted in the "
                         "budget")
        if nested is not None and nested.inner_audit is not None:
            summary = false_stop_rate(store.inner_audits(), cfg.direction, level="inner")
            lines.append(f"{summary.line()}; {s.inner_audit_steps} inner audit steps, not "
                         "counted in the budget")
    return lines


def _interruptible(out: Path, run: Any) -> Any:
    """Run ``run()``; on Ctrl-C say exactly what ``gesp-evo resume`` will do with ``out``."""
    from gesp_evo.experiment.runner import resume_hint

    try:
        return run()
    except KeyboardInterrupt:
        if (out / "run.db").exists():
            raise _Interrupted(f"gesp-evo: interrupted; {resume_hint(out)}") from None
        raise


def cmd_compare(args: argparse.Namespace) -> None:
    from gesp_evo.analysis.report import write_report
    from gesp_evo.experiment.cluster import cli_options
    from gesp_evo.experiment.suite import run_suite

    cluster, out = cli_options(args.ray, args.shared_dir, args.out, Path(args.suite))
    run_suite(args.suite, out, jobs=args.jobs, overrides=_overrides(args.set),
              progress=not args.quiet, cluster=cluster)
    md = write_report([out], out / "report", compare=args.compare, gif_frames=args.gif_frames,
                      jobs=args.jobs)
    print(f"report: {md}")
    print(f"page:   {md.with_suffix('.html')}")
    print(f"plot:   {md.parent / 'attainment.png'}")


def cmd_report(args: argparse.Namespace) -> None:
    from gesp_evo.analysis.report import write_report

    out = Path(args.out) if args.out else Path(args.dirs[0]) / "report"
    md = write_report(args.dirs, out, compare=args.compare, gif_frames=args.gif_frames,
                      jobs=args.jobs)
    print(md.read_text())
    print(f"report: {md}")
    print(f"page:   {md.with_suffix('.html')}")


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"--tgrace expects comma-separated fractions of t_max, got {text!r}") from None


def cmd_shadow(args: argparse.Namespace) -> None:
    import yaml

    from gesp_evo.analysis import shadow as S

    if args.body_stopper:
        _shadow_nested(args)
        return
    _refuse_nested_without_body_stoppers(args.dirs)
    rules = [r.strip() for r in (args.rule or "paper,simple").split(",") if r.strip()]
    if not rules or any(r not in ("paper", "simple") for r in rules):
        raise ConfigError(f"--rule expects paper, simple or paper,simple, got {args.rule!r}")
    stoppers = []
    for text in args.stopper or []:
        cfg = yaml.safe_load(text)
        if not isinstance(cfg, dict):
            raise ConfigError(f"--stopper expects a mapping such as '{{type: progress_rate, "
                              f"rate: 0.04}}', got {text!r}")
        stoppers.append(cfg)
    tgrace = S.PAPER_TGRACE if args.tgrace is None else _floats(args.tgrace)
    rows = S.analyse(args.dirs, tgrace, rules, stoppers)
    _write_shadow(args, S.markdown(rows), "Shadow replay", lambda path: S.plot(rows, path))


def _refuse_nested_without_body_stoppers(dirs: list[str]) -> None:
    """A nested run given to the flat replay: say which option replays it."""
    from gesp_evo.analysis.runs import find_stores
    from gesp_evo.experiment.store import Store

    for path in find_stores(list(dirs)):
        with Store.open(path) as store:
            nested = store.meta().get("nested")
        if nested:
            raise ConfigError(f"{path.parent}: a nested run: name the body stoppers to replay "
                              "with --body-stopper, e.g. '{type: no_gain, ratio: 0.5}'")


def _shadow_nested(args: argparse.Namespace) -> None:
    """``--body-stopper``: replay body stoppers on nested runs' complete learning curves."""
    from gesp_evo.analysis import shadow_nested as N

    for flag, value in (("--tgrace", args.tgrace), ("--rule", args.rule),
                        ("--stopper", args.stopper)):
        if value is not None:
            raise ConfigError(f"{flag} replays evaluation stoppers on a flat shadow run; with "
                              "--body-stopper (nested runs) give body stoppers only")
    rows = N.analyse_nested(args.dirs, N.parse_body_stoppers(args.body_stopper))
    _write_shadow(args, N.markdown(rows), "Shadow replay of body stoppers",
                  lambda path: N.plot(rows, path))


def _write_shadow(args: argparse.Namespace, text: str, title: str, plot: Any) -> None:
    """Write shadow.md and shadow.png to ``--out`` (default FIRST_DIR/shadow); print them."""
    out = Path(args.out) if args.out else Path(args.dirs[0]) / "shadow"
    out.mkdir(parents=True, exist_ok=True)
    (out / "shadow.md").write_text(f"# {title}\n\n" + text)
    plot(out / "shadow.png")
    print(text)
    print(f"table: {out / 'shadow.md'}")
    print(f"plot:  {out / 'shadow.png'}")


def cmd_resume(args: argparse.Namespace) -> None:
    from gesp_evo.experiment.config import validate_experiment
    from gesp_evo.experiment.runner import run_experiment
    from gesp_evo.experiment.store import Store

    with Store.open(args.dir) as store:
        meta = store.meta()
    if meta.get("status") == "done":
        raise StoreError(f"{args.dir}: this run is already finished")
    cfg = validate_experiment(meta["raw_config"], str(args.dir))
    out = Path(store.path).parent
    s = _interruptible(out, lambda: run_experiment(cfg, out, raw=meta["raw_config"],
                                                   labels=meta.get("labels"),
                                                   progress=not args.quiet, resume=True))
    print(f"run finished: {s.evaluations} evaluations, {s.steps} steps, best {s.best_fitness}")
    for line in _audit_lines(cfg, out, s):
        print(line)
    if s.stop_reason:
        print(f"run ended early: {s.stop_reason} (errors in the store's evaluations.error)")


def cmd_replay(args: argparse.Namespace) -> None:
    from gesp_evo.experiment.replay import replay

    for path in replay(args.source, args.out, terrain=args.terrain, frames=args.frames,
                       fps=args.fps, snapshot=args.snapshot):
        print(f"wrote {path}")


def cmd_arena_show(args: argparse.Namespace) -> None:
    from gesp_evo.experiment.replay import show_arena, show_body

    if args.body is not None:
        print(f"wrote {show_body(args.file, args.body, args.out)}")
        return
    print(f"wrote {show_arena(args.file, args.out)}")


def cmd_schema(args: argparse.Namespace) -> None:
    import json

    from gesp_evo.experiment.schema import json_schema

    print(json.dumps(json_schema(args.kind), indent=2))


def _version() -> str:
    from gesp_evo import __version__

    return f"gesp-evo {__version__}"


def _add_run(sub: Any) -> argparse.ArgumentParser:
    """The ``run`` subcommand (returned: the parser that reads a config or a store)."""
    r = sub.add_parser("run", help="run one experiment from a YAML config")
    r.add_argument("config")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config field")
    r.add_argument("--out", help="output directory (default runs/<name>)")
    r.add_argument("--workers", type=int, help="evaluate in N local processes")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)
    return r


def _add_compare(sub: Any) -> argparse.ArgumentParser:
    """The ``compare`` subcommand (returned: the parser that reads a config or a store)."""
    c = sub.add_parser("compare", help="run a suite (grid of experiments) and report")
    c.add_argument("suite")
    c.add_argument("--out", help="output directory (default runs/<suite name>)")
    c.add_argument("--jobs", type=int, default=1,
                   help="runs (then the report's pictures) in parallel processes")
    c.add_argument("--ray", metavar="ADDRESS", help="run the cells as tasks on the Ray cluster at "
                   "ADDRESS (auto, HOST:PORT), stores gathered here (docs/cluster.md)")
    c.add_argument("--shared-dir", metavar="DIR", help="with --ray: the suite directory, on a "
                   "filesystem every node sees; stores are written straight there")
    c.add_argument("--set", action="append", metavar="KEY=VALUE", help="override every run")
    c.add_argument("--compare", default="stopper", help="label compared within a panel")
    c.add_argument("--quiet", action="store_true")
    c.add_argument("--gif-frames", type=int, default=None,
                   help="simulated frames in each best creature's GIF (default: its whole "
                   "episode, sped up to fit)")
    c.set_defaults(func=cmd_compare)
    return c


def _add_report(sub: Any) -> argparse.ArgumentParser:
    """The ``report`` subcommand (returned: the parser that reads a config or a store)."""
    rep = sub.add_parser("report", help="HTML page, Markdown, plots and tables from finished runs")
    rep.add_argument("dirs", nargs="+")
    rep.add_argument("--out")
    rep.add_argument("--compare", default="stopper")
    rep.add_argument("--gif-frames", type=int, default=None,
                     help="simulated frames in each best creature's GIF (default: its whole "
                     "episode, sped up to fit)")
    rep.add_argument("--jobs", type=int, default=1,
                     help="draw the arms' pictures in N parallel processes")
    rep.set_defaults(func=cmd_report)
    return rep


def _add_shadow(sub: Any) -> argparse.ArgumentParser:
    """The ``shadow`` subcommand (returned: the parser that reads a config or a store)."""
    sh = sub.add_parser("shadow", help="replay stoppers offline on a shadow run's curves, or "
                        "body stoppers on a nested run's complete learning curves")
    sh.add_argument("dirs", nargs="+", help="shadow run directories (output.shadow: true), or "
                    "with --body-stopper nested runs without a body stopper")
    sh.add_argument("--tgrace", help="GESP t_grace values as fractions of t_max (1.0 = "
                    "Standard; default 0,0.05,0.2,0.5,1.0); flat shadow runs only")
    sh.add_argument("--rule", help="GESP rules to replay (default paper,simple); flat shadow "
                    "runs only")
    sh.add_argument("--stopper", action="append", metavar="YAML",
                    help="also replay this stopper config, e.g. '{type: progress_rate, rate: "
                    "0.04}'; flat shadow runs only")
    sh.add_argument("--body-stopper", action="append", metavar="YAML",
                    help="nested mode: replay this body stopper (a nested.body_stopper config, "
                    "e.g. '{type: no_gain, ratio: 0.5}', a YAML list of them, or a YAML file "
                    "holding either; repeatable) on each body's learning curve, frozen per "
                    "nested.body_stopper_sync bodies as live; reports the bodies halted, the "
                    "inner evaluations and steps saved, the false stops and the regret")
    sh.add_argument("--out", help="output directory (default FIRST_DIR/shadow)")
    sh.set_defaults(func=cmd_shadow)
    return sh


def _add_resume(sub: Any) -> argparse.ArgumentParser:
    """The ``resume`` subcommand (returned: the parser that reads a config or a store)."""
    res = sub.add_parser("resume", help="continue an interrupted run from its last checkpoint "
                         "(from the start, in the same directory, when it had none)")
    res.add_argument("dir")
    res.add_argument("--quiet", action="store_true")
    res.set_defaults(func=cmd_resume)
    return res


def _add_replay(sub: Any) -> argparse.ArgumentParser:
    """The ``replay`` subcommand (returned: the parser that reads a config or a store)."""
    rp = sub.add_parser("replay", help="GIF/MP4 and PNG of a 2D body (JSON file or run dir)")
    rp.add_argument("source", help="a body JSON file, a run directory or run.db")
    rp.add_argument("--out", default="replay.gif", help="output .gif or .mp4")
    rp.add_argument("--terrain", default=None)
    rp.add_argument("--frames", type=int, default=1000)
    rp.add_argument("--fps", type=int, default=25)
    rp.add_argument("--snapshot", default=None, help="also write a PNG snapshot here")
    rp.set_defaults(func=cmd_replay)
    return rp


def _add_arena(sub: Any) -> argparse.ArgumentParser:
    """The ``arena`` subcommands (returned: ``arena show``, which reads an arena file)."""
    ar = sub.add_parser("arena", help="exploration arena tools")
    asub = ar.add_subparsers(dest="arena_command", required=True)
    show = asub.add_parser("show", help="render an arena YAML file top-down to PNG")
    show.add_argument("file")
    show.add_argument("--out", default=None)
    show.add_argument("--body", default=None,
                      help="also draw a wheeled body: a genome JSON, a stored body (genome + "
                           "controller) or a nested arena run directory (its best body)")
    show.set_defaults(func=cmd_arena_show)
    return show


def _add_schema(sub: Any) -> argparse.ArgumentParser:
    """The ``schema`` subcommand (returned: the parser that reads a config or a store)."""
    sc = sub.add_parser("schema", help="print the JSON schema of an experiment or suite file "
                        "(for editors: the YAML language server)")
    sc.add_argument("kind", nargs="?", choices=("experiment", "suite"), default="experiment")
    sc.set_defaults(func=cmd_schema)
    return sc


def build_parser() -> argparse.ArgumentParser:
    """The whole command line: one ``_add_<command>`` per subcommand, ``--plugin`` on each."""
    p = argparse.ArgumentParser(prog="gesp-evo", description=__doc__.splitlines()[0])
    p.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    p.add_argument("--version", action="version", version=_version())
    sub = p.add_subparsers(dest="command", required=True)
    commands = [add(sub) for add in (_add_run, _add_compare, _add_report, _add_shadow,
                                     _add_resume, _add_replay, _add_arena, _add_schema)]
    for parser in commands:
        parser.add_argument("--plugin", action="append", metavar="MODULE", default=[],
                            help="import MODULE first (it registers stoppers, learners, tasks "
                            "or genomes); repeatable")
    return p


def _load_plugins(args: argparse.Namespace) -> None:
    """The installed packages' plugins (entry points), then every ``--plugin`` module."""
    from gesp_evo.experiment.config.plugins import load_entry_points, load_plugins

    load_entry_points()
    load_plugins(getattr(args, "plugin", None) or [], "--plugin")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        _load_plugins(args)
        args.func(args)
    except GespEvoError as exc:
        print(f"gesp-evo: error: {exc}", file=sys.stderr)
        return 2
    except _Interrupted as exc:
        print(str(exc), file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("gesp-evo: interrupted; 'gesp-evo resume DIR' continues an interrupted run from "
              "its last checkpoint (from the start when it had none)", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
