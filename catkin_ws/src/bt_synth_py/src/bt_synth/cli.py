"""bt-synth: the command line of the synthesizer.

Each subcommand is a thin shell over a ROS-free module: it parses arguments,
calls the module, prints the result and maps bad input (`InputError`) to one
clear message on stderr and exit status 1. No traceback reaches the user for
a problem in their files.

    bt-synth validate PATH...                       trees (.xml), libraries and scenarios (.yaml)
    bt-synth analyze TREE.xml --library LIB [--json]
    bt-synth evaluate TREE.xml --scenario S --runs N --seed K [--json]   f = M_r + T_r + S_r in a scenario
    bt-synth synth --scenario S --algorithm A --budget N --seed K -o OUT.xml | --out DIR   design a tree
                   [--target-income X] [--progress] [--jobs J | --scheduler ADDR] [--json]
    bt-synth compare --scenario S | --problem decision:SEED --algorithms all --seeds 10 --budget N --out DIR
                   [--jobs J] [--scheduler ADDRESS] [--runs R] [--unseen-runs 16]   a campaign on Dask

Options before the subcommand: --version; -v (debugging detail) and -q (warnings and errors
only) for the diagnostics, which go to stderr through `logging` (bt_synth.logs).

Long commands show a progress bar on stderr (when it is a terminal, or with
--progress). Ctrl-C or SIGTERM ends them with status 130 and no traceback;
`synth` first writes the best tree found so far.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
import threading
from pathlib import Path

from bt_synth import logs, paths
from bt_synth.errors import InputError

log = logging.getLogger(logs.LOGGER)

INTERRUPTED = 130          # exit status after Ctrl-C or SIGTERM, as a shell reports death by SIGINT


def _cmd_validate(args: argparse.Namespace) -> int:
    from bt_synth.validate import validate_path

    failed = 0
    for path in args.paths:
        try:
            kind = validate_path(Path(path), library_path=args.library)
        except InputError as err:
            log.error("%s", err)
            failed += 1
        else:
            print(f"{path}: valid {kind}")
    return 1 if failed else 0


def _cmd_analyze(args: argparse.Namespace) -> int:
    from bt_synth.analysis import analyze
    from bt_synth.groot import read_tree_file
    from bt_synth.library import load_library

    library = load_library(Path(args.library))
    tree = read_tree_file(Path(args.tree), library.catalogue)
    result = analyze(tree, library, source=args.tree)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2, sort_keys=False))
    else:
        print(result.format_text())
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from bt_synth.fitness import evaluate_file

    report = evaluate_file(Path(args.tree), args.scenario, runs=args.runs, seed=args.seed)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2, sort_keys=False))
    else:
        print(report.format_text())
    return 0


def _cmd_synth(args: argparse.Namespace) -> int:
    from bt_synth.progress import SearchProgress, progress_wanted
    from bt_synth.search.synth import SynthInterrupted, check_destinations, synth_scenario

    # Refuse an unwritable destination before a search of many minutes, not after it.
    if args.output is None and args.out is None:
        raise InputError("say where to write the tree: -o OUT.xml and/or --out DIR", "bt-synth synth")
    check_destinations(args.output, args.out)
    status = 0
    with SearchProgress(args.budget, enabled=progress_wanted(args.progress), label=args.algorithm) as progress:
        try:
            report = synth_scenario(args.scenario, output=args.output, out_dir=args.out, algorithm=args.algorithm,
                                    budget=args.budget, seed=args.seed, library=args.library, runs=args.runs,
                                    horizon=args.horizon, rollout_seed=args.rollout_seed,
                                    target_income=args.target_income, on_record=progress,
                                    jobs=args.jobs, scheduler=args.scheduler, start=args.start or ())
        except SynthInterrupted as stop:
            report, status = stop.report, INTERRUPTED
    if args.json:
        print(json.dumps(report.to_dict(), indent=2, sort_keys=False))
    else:
        print(report.format_text())
    if status == INTERRUPTED:
        print(f"bt-synth synth: interrupted after {report.result.evaluations} evaluations; the best tree so far "
              f"is in {report.output}", file=sys.stderr)
    return status


def _cmd_compare(args: argparse.Namespace) -> int:
    from bt_synth.compare import CampaignInterrupted, make_settings, parse_algorithms, run_campaign
    from bt_synth.progress import CampaignProgress, progress_wanted

    algorithms = parse_algorithms(args.algorithms)
    settings = make_settings(scenario=args.scenario, problem=args.problem, budget=args.budget, runs=args.runs,
                             horizon=args.horizon, unseen_runs=args.unseen_runs, unseen_seed=args.unseen_seed,
                             start=args.start or "")
    show = progress_wanted(args.progress)
    try:
        report = run_campaign(settings, algorithms=algorithms, seeds=list(range(args.first_seed,
                                                                                args.first_seed + args.seeds)),
                              out=Path(args.out), jobs=args.jobs, scheduler=args.scheduler,
                              progress=lambda total, done: CampaignProgress(total, done=done, enabled=show))
    except CampaignInterrupted as stop:
        print(f"bt-synth compare: {stop}", file=sys.stderr)
        return INTERRUPTED
    print((Path(args.out) / "results.md").read_text(encoding="utf-8"))
    for name, why in report.failed:
        print(f"bt-synth compare: run {name} failed: {why}", file=sys.stderr)
    return 0 if report.complete else 1


def _positive_int(text: str) -> int:
    try:
        value = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got '{text}'") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text}")
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bt-synth", description=__doc__.split("\n\n")[0])
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    loud = parser.add_mutually_exclusive_group()
    loud.add_argument("-v", "--verbose", dest="verbosity", action="store_const", const=1, default=0,
                      help="debugging detail on stderr")
    loud.add_argument("-q", "--quiet", dest="verbosity", action="store_const", const=-1,
                      help="only warnings and errors on stderr")
    from bt_synth.plan import DEFAULT_LIMITS

    limits = parser.add_argument_group("tree size limits (every tree file read; before the subcommand)")
    limits.add_argument("--max-tree-bytes", type=_positive_int, default=DEFAULT_LIMITS.max_bytes, metavar="N",
                        help=f"bytes of XML (default {DEFAULT_LIMITS.max_bytes})")
    limits.add_argument("--max-tree-nodes", type=_positive_int, default=DEFAULT_LIMITS.max_nodes, metavar="N",
                        help="elements of a file and nodes with SubTrees expanded "
                             f"(default {DEFAULT_LIMITS.max_nodes})")
    limits.add_argument("--max-tree-depth", type=_positive_int, default=DEFAULT_LIMITS.max_depth, metavar="N",
                        help=f"element nesting, root included (default {DEFAULT_LIMITS.max_depth})")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("validate", help="validate trees (.xml), libraries and scenarios (.yaml)")
    p.add_argument("paths", nargs="+", metavar="PATH")
    p.add_argument("--library", default=None,
                   help="library whose nodes a tree may use (default: the tree's TreeNodesModel, "
                        "else the shipped default library)")
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser("analyze", help="static analysis of a tree: τ per action, safety, counts")
    p.add_argument("tree", metavar="TREE.xml")
    p.add_argument("--library", default=str(paths.DEFAULT_LIBRARY), metavar="LIB.yaml")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=_cmd_analyze)

    p = sub.add_parser("evaluate", help="fitness f = M_r + T_r + S_r of a tree in a scenario (seeded rollouts)")
    p.add_argument("tree", metavar="TREE.xml")
    p.add_argument("--scenario", required=True, metavar="S",
                   help="a shipped scenario name (coop_search, adversarial, tracking, hunting) or a path")
    p.add_argument("--runs", type=_positive_int, default=None, metavar="N",
                   help="seeded runs of the scenario (default: the scenario's mission.runs)")
    p.add_argument("--seed", type=int, default=0, metavar="K", help="seed of the runs (default 0)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=_cmd_evaluate)

    from bt_synth.search import ALGORITHMS

    p = sub.add_parser("synth", help="design a tree for a scenario (MCTS-QPSO or a baseline) and write it as XML")
    p.add_argument("--scenario", required=True, metavar="S",
                   help="a shipped scenario name (coop_search, adversarial, tracking, hunting) or a path")
    p.add_argument("--library", default=None, metavar="LIB.yaml",
                   help="library of conditions, actions, groups and subtasks (default: the scenario's)")
    p.add_argument("--algorithm", default="mcts-qpso", choices=list(ALGORITHMS),
                   help="search algorithm (default mcts-qpso)")
    p.add_argument("--budget", required=True, type=_positive_int, metavar="N",
                   help="fitness evaluations the search may use (cache hits are free)")
    p.add_argument("--seed", type=int, default=0, metavar="K", help="seed of the search (default 0)")
    p.add_argument("--rollout-seed", type=int, default=None, metavar="K",
                   help="seed of the fitness rollouts (default: the search seed)")
    p.add_argument("--runs", type=_positive_int, default=None, metavar="N",
                   help="seeded runs per evaluation (default: the scenario's mission.runs)")
    p.add_argument("--horizon", type=_positive_float, default=None, metavar="SECONDS",
                   help="simulated time per run (default: the scenario's time_budget)")
    p.add_argument("--target-income", type=_finite_float, default=None, metavar="X",
                   help="stop once the best tree reaches this normalised income f / f_manual")
    p.add_argument("--start", action="append", default=None, metavar="manual|TREE.xml",
                   help="begin the search from this tree (manual: the scenario's hand-designed tree); repeatable")
    p.add_argument("-o", "--output", default=None, metavar="OUT.xml",
                   help="where to write the best tree (a scenario with roles: OUT.<role>.xml per role)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="directory for tree.xml, report.json and convergence.png (made if missing; a scenario "
                        "with roles: DIR/<role>/ per role and DIR/roles.json)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar on stderr (default: when stderr is a terminal)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--jobs", type=_positive_int, default=None, metavar="J",
                   help="worker processes for the fitness (default: every core; 1: no workers)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="evaluate on the workers of this Dask scheduler (tcp://host:port) instead")
    p.set_defaults(func=_cmd_synth)

    p = sub.add_parser("compare", help="a campaign: algorithms x seeds on a scenario or decision problem, on Dask")
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("--scenario", metavar="S", help="a shipped scenario name or a path")
    target.add_argument("--problem", metavar="decision:SEED[:CxA]",
                        help="a decision problem with a known optimum, e.g. decision:3 or decision:4:5x10")
    p.add_argument("--algorithms", default="all", metavar="all|A,B,...",
                   help=f"algorithms to compare (default all: {', '.join(ALGORITHMS)})")
    p.add_argument("--seeds", type=_positive_int, default=10, metavar="N", help="seeds per algorithm (default 10)")
    p.add_argument("--first-seed", type=int, default=0, metavar="K", help="seeds K .. K+N-1 (default 0)")
    p.add_argument("--budget", required=True, type=_positive_int, metavar="N", help="evaluations per run")
    p.add_argument("--runs", type=_positive_int, default=None, metavar="R",
                   help="scenario runs per evaluation (default: the scenario's mission.runs)")
    p.add_argument("--horizon", type=_positive_float, default=None, metavar="SECONDS",
                   help="simulated time per scenario run (default: the scenario's time_budget)")
    p.add_argument("--unseen-runs", type=_positive_int, default=16, metavar="N",
                   help="unseen runs each best tree is re-scored on (scenarios; default 16)")
    p.add_argument("--unseen-seed", type=int, default=1000, metavar="K", help="seed of the unseen runs (default 1000)")
    p.add_argument("--start", choices=["manual"], default=None,
                   help="every search starts from the scenario's manual tree (default: from nothing)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="campaign directory: runs/ (resumable), results.csv, results.md, convergence.png")
    p.add_argument("--jobs", type=_positive_int, default=None, metavar="J",
                   help="worker processes of the local Dask cluster (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler (e.g. tcp://host:8786) instead of a local cluster")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar on stderr (default: when stderr is a terminal)")
    p.set_defaults(func=_cmd_compare)
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version  # noqa: PLC0415
    try:
        return version("bt_synth")
    except PackageNotFoundError:
        return "unknown (not installed)"


def _terminate_as_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from bt_synth.plan import TreeLimits, default_limits, set_default_limits

    try:
        limits = TreeLimits(max_bytes=args.max_tree_bytes, max_nodes=args.max_tree_nodes,
                            max_depth=args.max_tree_depth)
    except ValueError as err:
        parser.error(str(err))
    logs.configure(args.verbosity)
    log.debug("bt-synth %s: %s", _version(), {k: v for k, v in vars(args).items() if k != "func"})
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate_as_interrupt)    # SIGTERM ends work like Ctrl-C
    previous_limits = default_limits()
    set_default_limits(limits)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        log.error("bt-synth %s: interrupted, nothing written", args.command)
        return INTERRUPTED
    except InputError as err:
        log.error("%s", err)
        return 1
    except OSError as err:
        log.error("%s: %s", getattr(err, "filename", "") or "", err.strerror or err)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        set_default_limits(previous_limits)


if __name__ == "__main__":
    sys.exit(main())
