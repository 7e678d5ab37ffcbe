"""``reprise``: the command line.

    reprise run PROGRAM [--fault SPEC]... [--rules FILE]... [--seed N] [--monitor full|pre|none]
                [--json]
    reprise check PROGRAM [--coverage] [--rules FILE]...
    reprise serve [--host H] [--port P]      (the HTTP service, ``server/``)

Exit codes: 0 the run completed (recovered or not needed), 3 it stopped
safely with no recovery, 2 bad input (program, fault spec, arguments).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from bridge.errors import RepriseError
from bridge.kb import KnowledgeBase
from bridge.language import Program, parse_program
from bridge.monitor import MONITOR_MODES, Monitor

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_HALTED = 3


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reprise", description="Automatic error recovery for robot programs."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a program on the simulated robot, monitored")
    run.add_argument("program", type=Path)
    run.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help="inject a fault: TYPE[@INDEX][:key=value,...], e.g. slip@6",
    )
    _rules_option(run)
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--monitor", choices=MONITOR_MODES, default="full")
    run.add_argument("--json", action="store_true", help="print one JSON object")
    check = sub.add_parser("check", help="parse and check a program, without running it")
    check.add_argument("program", type=Path)
    check.add_argument(
        "--coverage", action="store_true", help="list the facts no recovery rule could obtain again"
    )
    _rules_option(check)
    serve = sub.add_parser("serve", help="the HTTP service (settings also from REPRISE_*)")
    serve.add_argument("--host", default=None, help="default 127.0.0.1")
    serve.add_argument("--port", type=int, default=None, help="default 8000")
    serve.add_argument(
        "--executor",
        choices=("local", "ray"),
        default=None,
        help="where runs are carried out: worker processes here (local, the default) or Ray",
    )
    serve.add_argument("--address", default=None, help="with --executor ray: a Ray cluster to join")
    return parser


def _rules_option(command: argparse.ArgumentParser) -> None:
    command.add_argument(
        "--rules",
        action="append",
        default=[],
        type=Path,
        metavar="FILE",
        help="add the rules in FILE first, as POST /rules would (repeatable)",
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``reprise`` console script."""
    args = _parser().parse_args(argv)
    if args.command == "serve":
        return _serve(args)
    kb = KnowledgeBase()
    where = args.program
    try:
        kb.setup()
        for where in args.rules:
            _add_rules(where, kb)
        where = args.program
        program = _load(args.program, kb)
        if args.command == "check":
            return _check(program, kb, args.coverage)
        return _run(program, kb, args)
    except RepriseError as e:
        print(f"reprise: {where}: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader went away (reprise run ... | head)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK


def _read(path: Path, what: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except OSError as e:
        raise RepriseError(f"cannot read the {what}: {e.strerror}") from None
    except UnicodeDecodeError:
        raise RepriseError(f"the {what} is not UTF-8 text") from None


def _add_rules(path: Path, kb: KnowledgeBase) -> None:
    """Add a rule file's clauses, all or none, with the checks of POST /rules."""
    kb.add_rules(_read(path, "rule file"), f"file:{path}", kb.rule_set_version() + 1)


def _serve(args: argparse.Namespace) -> int:
    from server.main import serve  # the service is only imported when asked for
    from server.settings import Settings

    given = {
        "host": args.host,
        "port": args.port,
        "executor": args.executor,
        "ray_address": args.address,
    }
    overrides = {k: v for k, v in given.items() if v is not None}
    try:
        serve(Settings.load(**overrides))
    except RepriseError as e:
        print(f"reprise: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def _load(path: Path, kb: KnowledgeBase) -> Program:
    return parse_program(_read(path, "program"), kb)


def _check(program: Program, kb: KnowledgeBase, coverage: bool) -> int:
    print(f"{len(program.instructions)} instructions, {len(program.declarations)} declarations: ok")
    if coverage:
        report = kb.coverage(program.kb_declarations(), program.kb_instructions())
        for row in report:
            gaps = ", ".join(row["unrecoverable"]) or "none"
            print(f"line {row['line']}: {row['instruction']}")
            print(f"    establishes: {', '.join(row['establishes']) or '-'}")
            print(f"    needs: {', '.join(row['needs']) or '-'}")
            print(f"    no recovery rule obtains: {gaps}")
    return EXIT_OK


def _run(program: Program, kb: KnowledgeBase, args: argparse.Namespace) -> int:
    printer = None if args.json else _print_event
    monitor = Monitor(
        kb, program, faults=args.fault, seed=args.seed, mode=args.monitor, on_event=printer
    )
    result = monitor.run()
    if args.json:
        print(json.dumps(result.as_json(), indent=2))
    else:
        world = result.final_world
        print(f"{result.status}" + (f": {result.reason}" if result.reason else ""))
        print(
            f"on the fixture: {', '.join(world['on_fixture']) or 'nothing'}; "
            f"held: {world['held'] or 'nothing'}"
        )
    return EXIT_OK if result.status == "completed" else EXIT_HALTED


def _print_event(event: dict[str, Any]) -> None:
    kind = event["type"]
    detail = {k: v for k, v in event.items() if k not in ("seq", "type", "t", "proof")}
    text = ", ".join(f"{k}={v}" for k, v in detail.items())
    print(f"{event['t']:7.3f}s  {kind:<20} {text}")


if __name__ == "__main__":
    sys.exit(main())
