"""``uavfleet``: one entry point, one module per command.

Each command lives in its own module exposing ``add_arguments(parser)`` and ``run(args) -> int``;
the module is imported only when its command runs (or its ``--help`` is asked for), so
``uavfleet --help`` stays fast and a flight computer never imports training code.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from uavfleet import __version__
from uavfleet.core.errors import UavfleetError
from uavfleet.extras import missing_extra_hint, require

#: command -> (module, one-line help, one example). Every example runs as written from the
#: repository root (tests/test_cli_docs.py runs or parses each one).
COMMANDS: dict[str, tuple[str, str, str]] = {
    "train": (
        "uavfleet.train.cli",
        "train a coverage policy with multi-agent PPO",
        "uavfleet train --preset fast --env random:20x20:0.1:3 --out runs/mine",
    ),
    "export": (
        "uavfleet.train.export_cli",
        "export a checkpoint to TorchScript with a model card",
        "uavfleet export runs/mine --out policies/mine",
    ),
    "eval": (
        "uavfleet.evaluate.cli",
        "evaluate policies and baselines on a scenario suite",
        "uavfleet eval --suite paper-20x20 --maps 5 --baselines greedy,partition --out eval-out",
    ),
    "sim": (
        "uavfleet.evaluate.episode_cli",
        "run one simulated episode with a baseline, rendered",
        "uavfleet sim --env random:20x20:0.1:3 --policy greedy --seed 1",
    ),
    "fly": (
        "uavfleet.onboard.cli",
        "fly one vehicle with a policy (the onboard agent)",
        "uavfleet fly --vehicle udpin:127.0.0.1:14550 --id 0 --uavs 1 --mission field1 "
        "--area examples/areas/demo-field.json --policy policies/paper-20x20",
    ),
    "mesh": (
        "uavfleet.fusion.cli",
        "the map-sharing daemon, and mesh status",
        "uavfleet mesh status --mission field1 --connect tcp/127.0.0.1:7447",
    ),
    "mock-vehicle": (
        "sim.mock_vehicle_cli",
        "run one or more mock ArduCopter MAVLink vehicles",
        "uavfleet mock-vehicle --out udpout:127.0.0.1:14550 --home -35.3632,149.1652,584",
    ),
    "demo": (
        "uavfleet.demo.cli",
        "fly a fleet of mock vehicles over an area, end to end",
        "uavfleet demo --uavs 3 --out out/demo",
    ),
    "gcs": (
        "uavfleet.gcs.cli",
        "the ground station: a live web page of the fleet, or a replay",
        "uavfleet gcs --mission field1 --connect tcp/127.0.0.1:7447 "
        "--area examples/areas/demo-field.json",
    ),
    "plan": (
        "uavfleet.geo.plan_cli",
        "export an area as a QGroundControl .plan (fence, rally point, mission)",
        "uavfleet plan export --area examples/areas/demo-field.json --out demo-field.plan --force",
    ),
}

#: Exit status of an unexpected exception (a bug): apart from 1 (a mission that ran and
#: failed) and 2 (a usage or input error). 70 is EX_SOFTWARE of sysexits.h.
EXIT_INTERNAL = 70

LOG_LEVELS = ("debug", "info", "warning", "error", "critical")

log = logging.getLogger("uavfleet")


class _Parser(argparse.ArgumentParser):
    """Usage errors on one line (the full usage is one ``--help`` away), exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, _one_line(f"error: {message} (see '{self.prog} --help')") + "\n")


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description and epilog as written and shows every option's default."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        shown = default is not None and default is not False and default != []
        positional = not action.option_strings and action.nargs not in ("?", "*")
        if "default" in text or not shown or default is argparse.SUPPRESS or positional:
            return text
        return f"{text} (default: %(default)s)"


class _JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        entry: dict[str, Any] = {
            "t": round(record.created, 3),
            "level": record.levelname.lower(),
            "logger": record.name,
            "msg": record.getMessage(),
        }
        extra = getattr(record, "event", None)
        if isinstance(extra, dict):
            entry.update(extra)
        return json.dumps(entry, default=str)


def configure_logging(level: str, json_lines: bool) -> None:
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(
        _JsonFormatter() if json_lines else logging.Formatter("%(levelname)s %(name)s: %(message)s")
    )
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(level.upper())


def _logging_options(parser: Any, *, after_command: bool) -> None:
    # After the command, SUPPRESS leaves out what was not given, so the values given before
    # the command (or the defaults) stay.
    unset = {"default": argparse.SUPPRESS} if after_command else {}
    parser.add_argument(
        "--log-level",
        type=str.lower,
        choices=LOG_LEVELS,
        help="what to log (default: warning)",
        **({"default": "warning"} | unset),
    )
    parser.add_argument("--log-json", action="store_true", help="log as JSON lines", **unset)


def _top_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="uavfleet",
        description="Decentralized cooperative area coverage for UAV fleets.",
        epilog="Run 'uavfleet COMMAND --help' for a command's options and an example.",
        formatter_class=_HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"uavfleet {__version__}")
    _logging_options(parser, after_command=False)
    parser.add_argument(
        "command",
        choices=sorted(COMMANDS),
        metavar="COMMAND",
        help="; ".join(f"{name}: {text}" for name, (_, text, _) in COMMANDS.items()),
    )
    return parser


def command_parser(command: str) -> tuple[argparse.ArgumentParser, Any]:
    """The parser of one command (its options, the logging options, defaults and an example)
    and its module."""
    module_name, help_text, example = COMMANDS[command]
    module = importlib.import_module(module_name)
    parser = _Parser(prog=f"uavfleet {command}", description=help_text)
    module.add_arguments(parser)
    _logging_options(parser.add_argument_group("logging"), after_command=True)
    parser.formatter_class = _HelpFormatter
    parser.epilog = f"example:\n  {example}" + (f"\n\n{parser.epilog}" if parser.epilog else "")
    return parser, module


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns its exit status: 0 done, 1 a mission that ran and failed,
    2 a usage or input error, 130 interrupted, :data:`EXIT_INTERNAL` a bug."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # Options before the command are the top parser's; everything after it is the command's.
    split = next((i for i, a in enumerate(argv) if a in COMMANDS), len(argv))
    try:
        top_args = _top_parser().parse_args([*argv[:split], *argv[split : split + 1]])
        require(top_args.command)  # a missing extra is named before anything is written
        parser, module = command_parser(top_args.command)
        args = parser.parse_args(argv[split + 1 :], namespace=top_args)
        configure_logging(args.log_level, args.log_json)
        return int(module.run(args) or 0)
    except SystemExit as exc:  # --help, --version, or a usage error (already printed)
        return exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 2
    except ModuleNotFoundError as exc:  # an install without the extra this command needs
        hint = missing_extra_hint(top_args.command, exc)
        return _internal_error(exc) if hint is None else _fail(f"error: {hint}", 2)
    except UavfleetError as exc:
        return _fail(f"error: {exc}", 2)
    except OSError as exc:  # a file or folder the user named: unreadable, missing, in the way
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(f"error: {where}{exc.strerror or exc}", 2)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    except Exception as exc:
        return _internal_error(exc)


def _internal_error(exc: BaseException) -> int:
    log.debug("internal error", exc_info=exc)
    return _fail(
        f"internal error (a bug in uavfleet, please report it): {type(exc).__name__}: "
        f"{exc}; rerun with --log-level debug for the traceback",
        EXIT_INTERNAL,
    )


def _fail(line: str, status: int) -> int:
    print(_one_line(line), file=sys.stderr)
    return status


def _one_line(text: str) -> str:
    """One printable line, whatever a message (or an argument quoted in it) held."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in " ".join(text.split()))


if __name__ == "__main__":
    sys.exit(main())
