"""``tentacle bench SUITE -o OUTDIR``: generate a suite's problems, run every planner
configuration on every problem, write OMPL benchmark logs, a Markdown summary and plots.

Layout of ``OUTDIR``: ``problems/<family>/<id>.yaml`` (every generated scene file) and
``problems.jsonl`` (the manifest); ``results.jsonl`` (one record per problem x planner,
appended as runs finish; ``--resume`` continues it); ``run.json`` (how it was run);
``ompl/<family>.log`` (OMPL's benchmark log format, one experiment per family: feed them
to ``ompl_benchmark_statistics`` for Planner Arena); ``summary.md`` and ``plots/*.png``;
``logs/worker-*.log`` (the workers' log records).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

from planner.cli.args import int_at_least, seconds


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``tentacle bench``."""
    from planner.bench.baselines import PLANNERS

    p = subparsers.add_parser(
        "bench", help="run a benchmark suite",
        description="Generate the problems of a suite file, run every planner configuration "
        "on each in worker processes with hard timeouts, and write results.jsonl, OMPL "
        "benchmark logs, summary.md and plots into OUTDIR.")
    p.add_argument("suite", metavar="SUITE", nargs="?", default=None,
                   help="suite YAML file (or --family for the certified families)")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="output folder")
    p.add_argument("--jobs", type=int_at_least(1), default=1, metavar="N",
                   help="worker processes (default 1)")
    p.add_argument("--planners", nargs="+", default=list(PLANNERS), metavar="NAME",
                   help=f"configurations to run (default: {' '.join(PLANNERS)}); "
                   "module:function names a custom one")
    p.add_argument("--time-limit", type=seconds(), default=None, metavar="S",
                   help="seconds per run (default: the suite's time_limit)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local worker processes, or a Ray cluster (pip install "
                   "'tentacle-planner[ray]')")
    p.add_argument("--ray-address", default=None, metavar="ADDR",
                   help="Ray cluster to join (default: start a local one)")
    p.add_argument("--resume", action="store_true",
                   help="continue OUTDIR/results.jsonl: skip runs already recorded")
    p.add_argument("--families", nargs="+", default=None, metavar="NAME",
                   help="only these families")
    p.add_argument("--limit", type=int_at_least(1), default=None, metavar="N",
                   help="only the first N problems of each family")
    p.add_argument("--grace", type=seconds(positive=False), default=None, metavar="S",
                   help="seconds beyond the time limit before a run's worker is killed "
                   "(default 60)")
    p.add_argument("--compile", action="store_true",
                   help="compile every run's IK and trajectory NLP in the foreground (cached; "
                   "see tentacle plan --compile); compile time counts as build time")
    p.add_argument("--fresh", action="store_true",
                   help="run every (problem, planner) in a new worker process: nothing "
                   "built for one problem helps the next; build time is recorded per run")
    p.add_argument("--pin", action="store_true",
                   help="pin worker i to one core (the i-th allowed core, round robin)")
    p.add_argument("--warmup", action="store_true",
                   help="before the runs, compile every problem structure that two or more "
                   "problems share (as tentacle warmup; timed apart, in run.json), and start "
                   "no background compiles during the batch")
    p.add_argument("--family", action="append", default=None, metavar="NAME",
                   help="run certified families instead of a suite file: a family name "
                   "(repeat for more) or 'all'; each problem has a witness that proves it "
                   "feasible, or is infeasible by construction")
    p.add_argument("--count", type=int_at_least(1), default=None, metavar="N",
                   help="problems per certified family (default 50)")
    p.add_argument("--seed", type=int_at_least(0), default=None, metavar="S",
                   help="seed of the certified families (default 2026)")
    p.add_argument("--generate-only", action="store_true",
                   help="write the problems and stop")
    p.add_argument("--report-only", action="store_true",
                   help="rebuild logs, summary and plots from OUTDIR/results.jsonl")
    p.set_defaults(func=_cmd_bench)


class _Stop(Exception):
    """Ends ``tentacle bench`` with exit code ``code`` (its message already printed)."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


def _cmd_bench(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from planner.bench.runner import ResultsFile
    from planner.cli.args import EXIT_OK

    try:
        if args.family is not None:
            return _cmd_certified(args, out, err)
        suite = _checked_suite(args, err)
        outdir = Path(args.output)
        results = ResultsFile(outdir / "results.jsonl")
        if args.report_only:
            return _report(outdir, suite, results, out, err)
        _check_run(args, results, err)
        problems = _write_problems(args, suite, outdir, err)
        if args.generate_only:
            return EXIT_OK
        _run_batch(args, suite, problems, results, outdir, err)
    except _Stop as stop:
        return stop.code
    return _report(outdir, suite, results, out, err)


def _checked_planners(args: argparse.Namespace, err: TextIO) -> None:
    """Every planner name resolves, or a usage error."""
    from planner.bench.baselines import resolve
    from planner.cli.args import EXIT_USAGE

    for name in args.planners:
        try:
            resolve(name)
        except ValueError as exc:
            print(f"tentacle bench: {exc}", file=err)
            raise _Stop(EXIT_USAGE) from None


def _checked_suite(args: argparse.Namespace, err: TextIO) -> Any:
    """The suite of ``args.suite``, once every planner name and family is known."""
    from planner.bench.suite import SuiteError, load_suite
    from planner.cli.args import EXIT_INVALID_INPUT, EXIT_USAGE

    _checked_planners(args, err)
    if args.suite is None:
        print("tentacle bench: give a SUITE file or --family NAME", file=err)
        raise _Stop(EXIT_USAGE)
    for flag in ("count", "seed"):
        if getattr(args, flag) is not None:
            print(f"tentacle bench: --{flag} goes with --family", file=err)
            raise _Stop(EXIT_USAGE)
    try:
        suite = load_suite(args.suite)
    except SuiteError as exc:
        print(exc, file=err)
        raise _Stop(EXIT_INVALID_INPUT) from None
    if args.families:
        unknown = set(args.families) - {f.name for f in suite.families}
        if unknown:
            print(f"tentacle bench: no family {', '.join(sorted(unknown))} in {args.suite}",
                  file=err)
            raise _Stop(EXIT_USAGE)
    return suite


def _check_run(args: argparse.Namespace, results: Any, err: TextIO) -> None:
    """Refuse to overwrite results without ``--resume``, and the ray backend without Ray."""
    from planner.cli.args import EXIT_USAGE

    if results.path.exists() and not args.resume and not args.generate_only:
        print(f"tentacle bench: {results.path} exists: pass --resume to continue it or "
              "choose another OUTDIR", file=err)
        raise _Stop(EXIT_USAGE)
    if args.backend == "ray" and (args.fresh or args.pin):
        print("tentacle bench: --fresh and --pin go with --backend local", file=err)
        raise _Stop(EXIT_USAGE)
    if args.backend == "ray" and not args.generate_only:
        try:
            import ray  # noqa: F401
        except ImportError as exc:
            print(f"tentacle bench: the ray backend needs Ray ({exc}); pip install "
                  "'tentacle-planner[ray]'", file=err)
            raise _Stop(EXIT_USAGE) from None


def _write_problems(args: argparse.Namespace, suite: Any, outdir: Path, err: TextIO
                    ) -> list[tuple[Any, Path]]:
    """Generate the problems, write their scene files and ``problems.jsonl``: ``(problem,
    scene file)`` pairs in generation order."""
    from planner.bench.suite import SuiteError, generate, write_problem
    from planner.cli.args import EXIT_INVALID_INPUT

    outdir.mkdir(parents=True, exist_ok=True)
    problems = []
    try:
        for problem in generate(suite, families=tuple(args.families) if args.families
                                else None, limit=args.limit):
            path = write_problem(outdir, problem)
            problems.append((problem, path))
    except SuiteError as exc:
        print(exc, file=err)
        raise _Stop(EXIT_INVALID_INPUT) from None
    with (outdir / "problems.jsonl").open("w", encoding="utf-8") as fh:
        for problem, path in problems:
            fh.write(json.dumps({"id": problem.id, "family": problem.family,
                                 "index": problem.index, "variant": problem.variant,
                                 "seed": problem.seed, "draws": problem.attempts,
                                 "file": str(path.relative_to(outdir))}) + "\n")
    print(f"tentacle bench: {len(problems)} problems in {outdir / 'problems'}", file=err)
    return problems


def _run_batch(args: argparse.Namespace, suite: Any, problems: list[tuple[Any, Path]],
               results: Any, outdir: Path, err: TextIO) -> None:
    """Run every (problem, planner) not yet in ``results``, appending records as they
    finish; ``run.json`` records how (and for how long) the batch ran."""
    from planner.bench.runner import DEFAULT_GRACE, Progress, Task

    time_limit = suite.time_limit if args.time_limit is None else args.time_limit
    order = {f.name: i for i, f in enumerate(suite.families)}
    # round robin over the families (problem 0 of each, then 1, ...): a batch stopped
    # early has run the first problems of every family; workspaces keep every structure
    problems.sort(key=lambda pp: (pp[0].index, order[pp[0].family]))
    tasks = [Task(p.id, p.family, str(path), name, p.seed, time_limit)
             for p, path in problems for name in args.planners]
    done = results.done() if args.resume else set()
    todo = [t for t in tasks if t.key not in done]
    meta_path = outdir / "run.json"
    meta = _read_meta(meta_path, err) if args.resume else {}
    meta.update({"suite": suite.name, "suite_file": str(args.suite), "seed": suite.seed,
                 "time_limit": time_limit, "planners": list(args.planners),
                 "jobs": args.jobs, "backend": args.backend, "host": platform.node(),
                 "fresh": bool(args.fresh), "pin": bool(args.pin),
                 "command": "tentacle " + " ".join(sys.argv[1:]) if sys.argv else "",
                 "problems": len(problems)})
    meta.setdefault("started", datetime.now(UTC).isoformat(timespec="seconds"))
    _write_meta(meta_path, meta)
    print(f"tentacle bench: {len(tasks)} runs, {len(tasks) - len(todo)} already recorded, "
          f"{len(todo)} to go ({args.jobs} job{'s' * (args.jobs != 1)}, {time_limit:g} s "
          "each)", file=err)
    progress = Progress(len(tasks), err, initial=len(tasks) - len(todo))

    def sink(record: object) -> None:
        results.append(record)
        progress.update(record)  # type: ignore[arg-type]

    if args.warmup and todo:
        _warm(todo, meta, err)
        _write_meta(meta_path, meta)
    meta["environment"] = {name: os.environ.get(name) for name in (
        "TENTACLE_BACKGROUND_COMPILE", "TENTACLE_LOAD_COMPILED", "TENTACLE_CACHE")}
    grace = DEFAULT_GRACE if args.grace is None else args.grace
    t0 = time.perf_counter()
    # a `kill` (SIGTERM) stops the batch like Ctrl-C: workers are ended, results kept
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        _run(args, todo, sink, grace, outdir)
    finally:
        signal.signal(signal.SIGTERM, previous)
        meta["seconds"] = float(meta.get("seconds", 0.0)) + time.perf_counter() - t0
        _write_meta(meta_path, meta)
    progress.draw(final=True)
    meta["finished"] = datetime.now(UTC).isoformat(timespec="seconds")
    _write_meta(meta_path, meta)


def _warm(todo: list, meta: dict[str, Any], err: TextIO) -> None:
    """``--warmup``: compile the shared structures of the runs ``todo``, record it in
    ``meta``, and keep the workers (which inherit the environment) from starting
    background compiles."""
    from planner.bench.warmup import warm_shared
    from planner.cli.args import EXIT_INTERNAL
    from planner.nlp.compiled import CompileError

    print("tentacle bench: compiling the shared problem structures ...", file=err)
    try:
        done = warm_shared(t.scene_path for t in todo)
    except CompileError as exc:
        print(f"tentacle bench: --warmup: {exc}", file=err)
        raise _Stop(EXIT_INTERNAL) from None
    os.environ["TENTACLE_BACKGROUND_COMPILE"] = "0"
    meta["warmup"] = {"structures": done.structures, "seconds": round(done.seconds, 1)}
    print(f"tentacle bench: {done.structures} structures ready ({done.seconds:.0f} s)",
          file=err)


def _read_meta(path: Path, err: TextIO | None = None) -> dict[str, Any]:
    """``run.json``'s mapping; empty when it is missing, or unreadable (a batch killed while
    an older version wrote it non-atomically), which ``err`` is told."""
    if not path.exists():
        return {}
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        if err is not None:
            print(f"tentacle bench: {path} unreadable ({exc}); its run notes start afresh",
                  file=err)
        return {}
    return meta if isinstance(meta, dict) else {}


def _write_meta(path: Path, meta: dict[str, Any]) -> None:
    """Write ``run.json`` under a temporary name and rename it into place, so a kill at
    any moment leaves the old file or the new one, never half of one."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(meta, indent=2), encoding="utf-8")
    os.replace(tmp, path)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _run(args: argparse.Namespace, todo: list, sink: Callable, grace: float,
         outdir: Path) -> None:
    if args.backend == "ray":
        from planner.bench.ray_backend import run_ray

        run_ray(todo, sink, jobs=args.jobs, grace=grace, address=args.ray_address,
                options=_options(args))
    else:
        from planner.bench.runner import run_local

        run_local(todo, sink, jobs=args.jobs, grace=grace, log_dir=_logs(outdir),
                  options=_options(args), fresh=args.fresh, pin=args.pin)


def _options(args: argparse.Namespace) -> Any:
    """The workers' solver options: the defaults, derivatives compiled with --compile."""
    from planner.nlp import SolverOptions

    return SolverOptions(compile_derivatives=args.compile)


def _logs(outdir: Path) -> Path:
    path = outdir / "logs"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _report(outdir: Path, suite: Any, results: Any, out: TextIO, err: TextIO,
            summarise: Callable[[list, dict], str] | None = None) -> int:
    """Write OMPL logs, ``summary.md`` and plots from ``results`` and print the summary;
    ``summarise(records, run_meta)`` makes its text (default: the suite's tables)."""
    from planner.bench.ompl_log import write_logs
    from planner.bench.report import summary_markdown, write_plots
    from planner.cli.args import EXIT_OK, EXIT_USAGE

    records = results.records()
    if not records:
        print(f"tentacle bench: no results in {outdir}", file=err)
        return EXIT_USAGE
    meta = _read_meta(outdir / "run.json", err)
    logs = write_logs(records, outdir / "ompl", suite_name=suite.name, seed=suite.seed,
                      meta=meta)
    if summarise is None:
        text = summary_markdown(records, title=f"{suite.name}", meta=meta)
    else:
        text = summarise(records, meta)
    (outdir / "summary.md").write_text(text, encoding="utf-8")
    plots = write_plots(records, outdir / "plots")
    print(text, file=out)
    print(f"tentacle bench: wrote {outdir / 'summary.md'}, {len(logs)} OMPL logs in "
          f"{outdir / 'ompl'}, {len(plots)} plots", file=err)
    return EXIT_OK


# ---- certified families ----
def _cmd_certified(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    """``tentacle bench --family NAME ...``: generate the certified families, run them and
    report (see :mod:`planner.bench.certified.runs`)."""
    from planner.bench.certified.runs import (
        DEFAULT_COUNT,
        DEFAULT_SEED,
        DEFAULT_TIME_LIMIT,
        CertifiedSuite,
        FamilyName,
        family_names,
        write_families,
    )
    from planner.bench.runner import ResultsFile
    from planner.cli.args import EXIT_OK, EXIT_USAGE

    _checked_planners(args, err)
    if args.suite is not None or args.families or args.limit:
        print("tentacle bench: --family runs the certified families: no SUITE, "
              "--families or --limit with it", file=err)
        raise _Stop(EXIT_USAGE)
    known = family_names()
    names = known if "all" in args.family else tuple(dict.fromkeys(args.family))
    unknown = sorted(set(names) - set(known))
    if unknown:
        print(f"tentacle bench: no certified family {', '.join(unknown)}; choose from "
              f"{', '.join(known)} or all", file=err)
        raise _Stop(EXIT_USAGE)
    outdir = Path(args.output)
    results = ResultsFile(outdir / "results.jsonl")
    seed = DEFAULT_SEED if args.seed is None else args.seed
    time_limit = DEFAULT_TIME_LIMIT if args.time_limit is None else args.time_limit
    if args.report_only:
        suite = CertifiedSuite("certified-v1", seed, time_limit,
                               tuple(FamilyName(n) for n in names))
        return _certified_report(outdir, suite, results, out, err)
    _check_run(args, results, err)
    count = DEFAULT_COUNT if args.count is None else args.count
    suite, problems = write_families(names, count, seed, outdir, time_limit)
    print(f"tentacle bench: {len(problems)} certified problems in {outdir / 'problems'}",
          file=err)
    if args.generate_only:
        return EXIT_OK
    args.time_limit = time_limit
    _run_batch(args, suite, problems, results, outdir, err)
    return _certified_report(outdir, suite, results, out, err)


def _certified_report(outdir: Path, suite: Any, results: Any, out: TextIO, err: TextIO
                      ) -> int:
    """:func:`_report` with the certified families' table
    (:mod:`planner.bench.certified.report`)."""
    from planner.bench.certified.report import (
        family_rows,
        independent_rejects,
        load_manifest,
        summary_markdown,
    )

    def summarise(records: list, meta: dict) -> str:
        problems = load_manifest(outdir)
        rejects = independent_rejects(outdir, records, problems, int(meta.get("jobs", 1)))
        rows = family_rows(records, problems, rejects, meta.get("planners"))
        header = (f"{meta.get('problems', '?')} problems, {len(records)} runs, "
                  f"{meta.get('time_limit', suite.time_limit)} s per run, "
                  f"{meta.get('jobs', '?')} job(s); `{meta.get('command', '')}`")
        return summary_markdown(rows, title=suite.name, header=header)

    return _report(outdir, suite, results, out, err, summarise)
