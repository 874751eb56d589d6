"""The ``dualpose`` command: the GUI by default, or a subcommand.

``dualpose [FILE] [--screenshot OUT.png] [--size WxH]`` starts the GUI; ``dualpose SUBCOMMAND ...``
runs a command-line tool.  Each subcommand lives in its own module of this package with
``add_arguments(parser)`` and ``run(args) -> int``; a :class:`geometry.errors.DualPoseError`
escaping ``run`` becomes a one-line message on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from geometry.errors import DualPoseError

#: subcommand name -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "info": ("app.cli.info", "print the validation report of a mesh file"),
    "skeleton": ("app.cli.skeleton", "extract a skeleton from a mesh (JSON, RigNet txt)"),
    "eval-rig": ("app.cli.eval_rig", "score a rig or skeleton against a ground-truth rig"),
    "rig": ("app.cli.rig", "bind a mesh's skin to its skeleton, write a RigNet rig"),
    "export": ("app.cli.export", "export a project or a mesh (rigged automatically) as glTF"),
    "render": ("app.cli.render", "render a project's animation to a PNG sequence"),
}

EXIT_USAGE = 2


def _configure_logging(verbose: bool) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )


def _subcommand_parser(command: str) -> argparse.ArgumentParser:
    """The parser of one subcommand; only its module is imported (start-up stays quick)."""
    parser = argparse.ArgumentParser(prog="dualpose", description="DualPose command-line tools")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            importlib.import_module(module).add_arguments(p)
    return parser


def gui_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
        parser = _subcommand_parser(first)
        args = parser.parse_args(args_list)
        _configure_logging(args.verbose)
        module = importlib.import_module(SUBCOMMANDS[args.command][0])
        try:
            return int(module.run(args) or 0)
        except DualPoseError as exc:
            print(f"dualpose {args.command}: error: {exc}", file=sys.stderr)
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
