"""``python -m pipeline COMMAND ...`` (also installed as ``sln``).

Each command lives in ``pipeline/commands/<name>.py`` and defines ``HELP`` (one line),
``configure(parser)`` and ``run(args) -> int``. Commands are imported only when used, so
``sln --help`` stays fast and a broken optional dependency only affects its own command.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from .errors import InputError


def _command_modules() -> dict[str, str]:
    """Command name -> module name; ``import_.py`` (``import`` is a Python keyword) is
    ``sln import``."""
    from . import commands

    mods = sorted(m.name for m in pkgutil.iter_modules(commands.__path__)
                  if not m.name.startswith("_"))
    return {m.removesuffix("_"): m for m in mods}


def _command_names() -> list[str]:
    return sorted(_command_modules())


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    modules = _command_modules()
    names = sorted(modules)
    parser = argparse.ArgumentParser(prog="sln", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    if argv and argv[0] in names:
        # Import only the chosen command; list the others by name alone.
        chosen = importlib.import_module(f"pipeline.commands.{modules[argv[0]]}")
        for name in names:
            if name == argv[0]:
                chosen.configure(sub.add_parser(name, help=chosen.HELP, description=chosen.HELP))
            else:
                sub.add_parser(name)
    else:
        for name in names:
            module = importlib.import_module(f"pipeline.commands.{modules[name]}")
            sub.add_parser(name, help=module.HELP)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    module = importlib.import_module(f"pipeline.commands.{modules[args.command]}")
    try:
        return int(module.run(args) or 0)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
