"""The ``dualpose`` command: the GUI by default, or a subcommand.

``dualpose [FILE] [--screenshot OUT.png] [--size WxH]`` starts the GUI; ``dualpose SUBCOMMAND ...``
runs a command-line tool.  Each subcommand lives in its own module of this package with
``add_arguments(parser)`` and ``run(args) -> int``; a :class:`geometry.errors.DualPoseError`
escaping ``run`` becomes a one-line message on stderr and exit status 2, and so does a usage error
(``dualpose CMD: error: ...  (see dualpose CMD --help)``).  Whatever else would reach stderr on the
way (Python warnings, the details of a multi-line message) is logged at debug level: ``--verbose``
shows it.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence
from typing import NoReturn

from geometry.errors import DualPoseError

#: subcommand name -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "info": ("app.cli.info", "print the validation report of a mesh file"),
    "skeleton": ("app.cli.skeleton", "extract a skeleton from a mesh (JSON, RigNet txt)"),
    "eval-rig": ("app.cli.eval_rig", "score a rig or skeleton against a ground-truth rig"),
    "rig": ("app.cli.rig", "bind a mesh's skin to its skeleton, write a RigNet rig"),
    "export": ("app.cli.export", "export a project or a mesh (rigged automatically) as glTF"),
    "render": ("app.cli.render", "render a project's animation to a PNG sequence"),
    "batch": ("app.cli.batch", "rig a folder of meshes on a Dask cluster, with a manifest"),
}

EXIT_USAGE = 2

logger = logging.getLogger(__name__)


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (exit status 2).

    argparse prints the whole usage block before the message; the block stays in ``--help``.
    """

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {one_line(message)}  "
                              f"(see {self.prog} --help)\n")


def one_line(message: object) -> str:
    """The first non-empty line of ``message``; the rest is logged at debug level."""
    lines = [ln.strip() for ln in str(message).splitlines() if ln.strip()]
    if len(lines) > 1:
        logger.debug("full message: %s", "\n".join(lines))
    return lines[0] if lines else str(message).strip()


def _configure_logging(verbose: bool) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    # numpy's RuntimeWarnings and the like would print lines of their own before the message:
    # they go to the log, shown with --verbose.
    logging.captureWarnings(True)
    logging.getLogger("py.warnings").setLevel(logging.DEBUG if verbose else logging.CRITICAL)


def _subcommand_parser(command: str) -> tuple[argparse.ArgumentParser, argparse.ArgumentParser]:
    """The parser and the subcommand's own parser; only its module is imported (start-up
    stays quick)."""
    parser = OneLineParser(prog="dualpose", description="DualPose command-line tools")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    own = parser
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                parser_class=OneLineParser)
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            importlib.import_module(module).add_arguments(p)
            own = p
    return parser, own


def gui_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="dualpose",
        description="Pose and animate a 3D character by drawing. "
        f"Subcommands: {', '.join(SUBCOMMANDS)} (dualpose COMMAND --help).",
    )
    parser.add_argument("file", nargs="?", help="mesh or project to open (default: demo character)")
    parser.add_argument(
        "--screenshot", metavar="OUT.png", help="render the window to a PNG, exit"
    )
    parser.add_argument("--size", default="1280x800", metavar="WxH", help="window size")
    parser.add_argument("--no-demo", action="store_true", help="start with an empty scene")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``dualpose`` console script."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    first = next((a for a in args_list if not a.startswith("-")), None)
    if first in SUBCOMMANDS:
        parser, own = _subcommand_parser(first)
        args, extra = parser.parse_known_args(args_list)
        if extra:  # named by the subcommand, whose --help lists what it takes
            own.error(f"unrecognized arguments: {' '.join(extra)}")
        _configure_logging(args.verbose)
        module = importlib.import_module(SUBCOMMANDS[args.command][0])
        try:
            return int(module.run(args) or 0)
        except DualPoseError as exc:
            print(f"dualpose {args.command}: error: {one_line(exc)}", file=sys.stderr)
            return EXIT_USAGE
        except MemoryError:
            logger.debug("out of memory", exc_info=True)
            print(f"dualpose {args.command}: error: out of memory; the input is too large for "
                  "this machine", file=sys.stderr)
            return EXIT_USAGE
        except KeyboardInterrupt:
            print(f"dualpose {args.command}: interrupted", file=sys.stderr)
            return 130
    args = gui_parser().parse_args(args_list)
    _configure_logging(args.verbose)
    from app.gui import run_gui

    return run_gui(args)


def gui_main() -> int:
    """Entry point of the ``dualpose-gui`` windowed script (no console on Windows)."""
    return main()
