"""The ``rheoframe`` command line: an application layer over the library.

Each subcommand is a plug-in module with ``add_subparser(subparsers)``, which adds its
parser and sets ``func`` (called with the parsed arguments).  :data:`COMMANDS` lists them;
only the module of the command being run is imported, so ``rheoframe --help``,
``rheoframe --version`` and ``rheoframe cache info`` load no models, protocols or plotting.
To add a command, add one line to :data:`COMMANDS`.

User errors (a bad flag or value, a missing file, an input the library refuses with a
``ValueError``/``TypeError``) end in one line on stderr and exit status 2, without a
traceback (``--traceback`` shows it).  Any other exception is a bug and shows its traceback.

Help is plain text: every parser is a :class:`Parser`, whose formatter passes descriptions
and help strings through :func:`plain_text`, so plug-ins may use their (reST or Markdown)
module docstrings as descriptions as they are.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import re
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NoReturn

from rheoframe._version import __version__

__all__ = ["Command", "COMMANDS", "Parser", "build_parser", "main", "plain_text"]

USAGE_ERROR = 2        # exit status of a user error (argparse's)
INTERRUPTED = 130      # exit status after Ctrl-C (128 + SIGINT)


@dataclass(frozen=True)
class Command:
    """A subcommand: its name, the plug-in module that adds it, a one-line help."""

    name: str
    module: str
    help: str


COMMANDS: tuple[Command, ...] = (
    Command("figures", "rheoframe.apps.figures", "reproduce the paper's continuum figures"),
    Command("vertex", "rheoframe.models.vertex.cli", "vertex-model simulations (CSV + PNG)"),
    Command("cache", "rheoframe.apps.cache_cli", "inspect or clear the compiled-code cache"),
    Command("sweep", "rheoframe.apps.sweep_cli", "parameter sweeps on Dask (resumable store)"),
    Command("fit", "rheoframe.apps.fit_cli", "fit a model to data files (TOML spec)"),
    Command("paper", "rheoframe.apps.paper", "vertex sweeps + continuum fit, Figs. 2 and 3"),
)


# :role:`text`, :role:`~a.b.name` (-> name), :role:`title <target>` (-> title)
_ROLE = re.compile(r":[a-z]+(?::[a-z]+)?:`(~?)([^`<]*?)\s*(?:<[^`>]*>)?`")
_MARKUP = (
    (re.compile(r"``(.+?)``", re.S), r"\1"),                      # reST literals
    (re.compile(r"\*\*(\S(?:.*?\S)?)\*\*", re.S), r"\1"),            # bold
    (re.compile(r"(?<![\w`])`([^`\n]+)`(?![\w`])"), r"\1"),          # Markdown code
    (re.compile(r"\[([^\]\n]+)\]\(([^)\s]+)\)"), r"\1 (\2)"),          # Markdown links
    (re.compile(r"(\S)::$", re.M), r"\1:"),                        # reST literal-block marker
)


def _role(match: re.Match) -> str:
    tilde, text = match.groups()
    return text.rsplit(".", 1)[-1] if tilde else text.lstrip(".")


def plain_text(text: str) -> str:
    """``text`` (a docstring in reST or Markdown) as plain text, for ``--help``.

    Roles become their text (``:class:`~a.b.Name``` -> ``Name``), literals, bold and
    Markdown code lose their markers, Markdown links become ``text (url)``, a line-ending
    ``::`` becomes ``:``.  Layout (lines, indentation) is kept.

    Examples
    --------
    >>> plain_text("``rheoframe fit``: see :mod:`rheoframe.fit.spec` and **docs**::")
    'rheoframe fit: see rheoframe.fit.spec and docs:'
    """
    text = _ROLE.sub(_role, text)
    for pattern, replacement in _MARKUP:
        text = pattern.sub(replacement, text)
    return text


class _PlainText(argparse.HelpFormatter):
    """Formats descriptions, epilogs and help strings through :func:`plain_text`."""

    def _format_text(self, text: str) -> str:
        return super()._format_text(plain_text(text))

    def _expand_help(self, action: argparse.Action) -> str:
        return plain_text(super()._expand_help(action))


@functools.cache
def _plain_formatter(formatter: type[argparse.HelpFormatter]) -> type[argparse.HelpFormatter]:
    """``formatter`` (an argparse formatter class) writing plain text."""
    if issubclass(formatter, _PlainText):
        return formatter
    return type(f"Plain{formatter.__name__}", (_PlainText, formatter), {})


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line naming the problem, exit status 2, and
    whose help is plain text (:func:`plain_text`, whatever ``formatter_class`` it is given).
    """

    def __init__(self, **kwargs: Any) -> None:
        kwargs["formatter_class"] = _plain_formatter(kwargs.get("formatter_class",
                                                                argparse.HelpFormatter))
        super().__init__(**kwargs)

    def error(self, message: str) -> NoReturn:
        """Exit with status 2 after one line naming the problem."""
        self.exit(USAGE_ERROR, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser(argv: Sequence[str] = ()) -> Parser:
    """The parser, with the full parser of the command named in ``argv`` (if any) and a
    placeholder for the others (their help line only; the plug-ins are not imported).
    """
    parser = Parser(prog="rheoframe", description="Rheology of biological tissue: "
                    "the continuum and vertex models of Fielding, Cochran, Huang, Bi & "
                    "Marchetti, their figures and protocols.")
    parser.add_argument("--version", action="version", version=f"rheoframe {__version__}")
    parser.add_argument("--traceback", action="store_true",
                        help="show the traceback of an error instead of one line")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND",
                                parser_class=Parser)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    for command in COMMANDS:
        if command.name == chosen:
            importlib.import_module(command.module).add_subparser(sub)
        else:
            sub.add_parser(command.name, help=command.help)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rheoframe`` with ``argv`` (default: ``sys.argv[1:]``); returns the exit status.

    Raises
    ------
    SystemExit
        After ``--help``, ``--version`` or a user error (status 2, one line on stderr).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    start = time.perf_counter()
    parser = build_parser(argv)
    args, extra = parser.parse_known_args(argv)
    if extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if args.command is None:
        parser.error(f"a command is required: {', '.join(c.name for c in COMMANDS)}")
    if getattr(args, "func", None) is None:             # e.g. "rheoframe cache" alone
        parser.error(f"'{args.command}' needs a subcommand: see 'rheoframe {args.command} "
                     f"--help'")
    try:
        args.func(args)
    except KeyboardInterrupt:
        print(f"rheoframe {args.command}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except (ValueError, TypeError, OSError) as error:
        if args.traceback:
            raise
        message = " ".join(str(error).split()) or type(error).__name__
        print(f"rheoframe {args.command}: error: {message}", file=sys.stderr)
        return USAGE_ERROR
    except SystemExit as stop:                           # a plug-in's own refusal
        if isinstance(stop.code, str):
            print(f"rheoframe {args.command}: error: {stop.code}", file=sys.stderr)
            return USAGE_ERROR
        raise
    print(f"rheoframe {args.command}: {time.perf_counter() - start:.2f} s in total",
          file=sys.stderr)
    return 0
