"""``python -m pipeline COMMAND ...`` (also installed as ``sln``).

Each command lives in ``pipeline/commands/<name>.py`` and defines ``HELP`` (one line),
``configure(parser)`` and ``run(args) -> int``. Commands are imported only when used, so
``sln --help`` stays fast and a broken optional dependency only affects its own command.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import pkgutil
import sys

from . import errors
from .errors import InputError

# Checked for every command before it runs (one line, exit 2; see docs/formats.md, "Limits"):
# argument name -> (lowest, highest, commands it applies to; None: all that have it).
INT_LIMITS = {
    "seed": (0, errors.SEED_MAX, None),
    "resolution": (1, errors.MAX_RESOLUTION, None),
    "spp": (1, errors.MAX_SPP, None),
    "n": (1, errors.MAX_LAYOUTS, ("sample", "generate", "exemplar")),
    "threads": (1, errors.MAX_THREADS, None),
}
# Commands that render with Mitsuba at --resolution and --spp (the product is bounded too).
RENDERING = ("render", "make_targets", "pictures")
# Outputs claimed before the command runs (checked writable, locked against a second writer):
# command -> [(argument, "dir" | "file", option name)]. Folders of the commands with
# --overwrite must be new or empty unless it is given.
OUTPUTS = {
    "sample": [("out", "dir", "--out")], "generate": [("out", "dir", "--out")],
    "exemplar": [("out", "dir", "--out")], "import": [("out", "dir", "--out")],
    "evaluate": [("out", "dir", "--out")], "make_targets": [("out", "dir", "--out")],
    "data": [("out", "dir", "--out")], "render": [("output", "file", "--output")],
    "plot": [("out", "file", "--out")], "pictures": [("out", "file", "--out")],
    "export": [("glb", "file", "--glb"), ("xml", "file", "--xml")],
    "train": [("out", "file", "--out"), ("state", "file", "--state")],
}
EMPTY_UNLESS_OVERWRITE = ("sample", "generate", "exemplar", "import")
# Commands whose --out folder is replaced as a whole (never the current folder or its parents).
WHOLE_FOLDER = ("sample", "generate", "exemplar", "import", "make_targets")


def _command_modules() -> dict[str, str]:
    """Command name -> module name; ``import_.py`` (``import`` is a Python keyword) is
    ``sln import``."""
    from . import commands

    mods = sorted(m.name for m in pkgutil.iter_modules(commands.__path__)
                  if not m.name.startswith("_"))
    return {m.removesuffix("_"): m for m in mods}


def _command_names() -> list[str]:
    return sorted(_command_modules())


def check_args(command: str, args: argparse.Namespace) -> None:
    """The limits every command shares: seeds, image sizes, counts, the Mitsuba variant."""
    for name, (lo, hi, only) in INT_LIMITS.items():
        value = getattr(args, name, None)
        if value is not None and (only is None or command in only):
            flag = "-n" if name == "n" else f"--{name.replace('_', '-')}"
            errors.check_int(value, f"{command}: {flag}", lo, hi)
    if command in RENDERING and getattr(args, "kind", "rgb") == "rgb":
        errors.check_image(getattr(args, "resolution", None), getattr(args, "spp", None),
                           what=command)
    device = getattr(args, "device", None)
    if device is not None:
        errors.check_device(device, f"{command}: --device")
    variant = getattr(args, "variant", None)
    if variant is not None and not (variant.endswith("_ad_rgb")):
        raise InputError(f"{command}: --variant {variant!r} cannot be used (our renderer "
                         "needs an autodiff RGB variant): use llvm_ad_rgb (CPU) or cuda_ad_rgb "
                         "(GPU)")


def claimed_outputs(command: str, args: argparse.Namespace) -> contextlib.ExitStack:
    """Check and lock the command's outputs (see OUTPUTS) before it does any work."""
    from .io import claim_output

    stack = contextlib.ExitStack()
    try:
        seen = set()
        for name, kind, flag in OUTPUTS.get(command, ()):
            value = getattr(args, name, None)
            if value is None or str(value) in seen:
                continue
            seen.add(str(value))
            empty = command in EMPTY_UNLESS_OVERWRITE and not getattr(args, "overwrite", False)
            stack.enter_context(claim_output(value, kind=kind, what=flag, must_be_empty=empty,
                                             whole=command in WHOLE_FOLDER))
    except BaseException:
        stack.close()
        raise
    return stack


def main(argv: list[str] | None = None) -> int:
    """The command line: see the module docstring. Returns the exit status (errors: 2,
    Ctrl-C: 130, SIGTERM: 143; one line on stderr each)."""
    return errors.run_cli(lambda: _main(argv))


def _main(argv: list[str] | None) -> int:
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
    check_args(args.command, args)
    with claimed_outputs(args.command, args):
        return int(module.run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
