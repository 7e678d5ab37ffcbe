"""``reprise``: the command line.

    reprise run PROGRAM [--fault SPEC]... [--seed N] [--monitor full|pre|none] [--json]
    reprise check PROGRAM [--coverage]
    reprise serve [--host H] [--port P]      (the HTTP service, ``server/``)

Exit codes: 0 the run completed (recovered or not needed), 3 it stopped
safely with no recovery, 2 bad input (program, fault spec, arguments).
"""

from __future__ import annotations

import argparse
import json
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
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--monitor", choices=MONITOR_MODES, default="full")
    run.add_argument("--json", action="store_true", help="print one JSON object")
    check = sub.add_parser("check", help="parse and check a program, without running it")
    check.add_argument("program", type=Path)
    check.add_argument(
        "--coverage", action="store_true", help="list the facts no recovery rule could obtain again"
    )
    serve = sub.add_parser("serve", help="the HTTP service (settings also from REPRISE_*)")
    serve.add_argument("--host", default=None, help="default 127.0.0.1")
    serve.add_argument("--port", type=int, default=None, help="default 8000")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``reprise`` console script."""
    args = _parser().parse_args(argv)
    if args.command == "serve":
        return _serve(args)
    kb = KnowledgeBase()
    try:
        kb.setup()
        program = _load(args.program, kb)
        if args.command == "check":
            return _check(program, kb, args.coverage)
        return _run(program, kb, args)
    except RepriseError as e:
        print(f"reprise: {args.program}: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT


def _serve(args: argparse.Namespace) -> int:
    from server.main import serve  # the service is only imported when asked for
    from server.settings import Settings

    overrides = {k: v for k, v in (("host", args.host), ("port", args.port)) if v is not None}
    try:
        serve(Settings(**overrides))
    except RepriseError as e:
        print(f"reprise: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def _load(path: Path, kb: KnowledgeBase) -> Program:
    try:
        source = path.read_text(encoding="utf-8")
    except OSError as e:
        raise RepriseError(f"cannot read the program: {e.strerror}") from None
    except UnicodeDecodeError:
        raise RepriseError("the program is not UTF-8 text") from None
    return parse_program(source, kb)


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
