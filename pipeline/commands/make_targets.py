"""``python -m pipeline make_targets (--default | --n N --out DIR | --layouts DIR --out DIR)
[--resolution 128] [--spp 64] [--seed 0] [--start 0]``.

Renders held-out test-split rooms (or, with ``--layouts``, any folder of ``sln-layout/1``
files, such as ``sln import``'s output) into refinement target EXRs (depth, labels, instances; the
camera, scene graph and ground-truth layout in the header). ``--default`` re-creates the shipped
``scenes/targets/default.exr`` (test room 0) that ``run_refine.py`` refines when given no target.
"""
from __future__ import annotations

HELP = ("render held-out test rooms (or a folder of layouts) to refinement target EXRs, or "
        "re-create the default target")


def configure(parser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--default", action="store_true",
                     help="re-create scenes/targets/default.exr (test room 0)")
    src.add_argument("--n", type=int, help="number of test rooms to render")
    src.add_argument("--layouts", default=None, metavar="DIR",
                     help="render every sln-layout/1 file of DIR (e.g. sln import's output)")
    parser.add_argument("--out", default=None, help="output folder (with --n or --layouts)")
    parser.add_argument("--overwrite", action="store_true",
                        help="with --layouts: replace a non-empty --out")
    parser.add_argument("--start", type=int, default=0, help="first test room (0)")
    parser.add_argument("--resolution", type=int, default=128)
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0, help="seeds the graphs and the render")
    parser.add_argument("--variant", default="llvm_ad_rgb", help="Mitsuba variant")


def run(args) -> int:
    import mitsuba as mi

    from ..errors import InputError
    from ..render import targets

    if args.n is not None and (args.n < 1 or args.out is None):
        raise InputError("--n needs a positive count and --out DIR")
    if args.layouts is not None and args.out is None:
        raise InputError("--layouts needs --out DIR for the target EXRs")
    if args.resolution < 8 or args.spp < 1:
        raise InputError(f"--resolution must be >= 8 and --spp >= 1, got {args.resolution}, "
                         f"{args.spp}")
    try:
        mi.set_variant(args.variant)
    except Exception as exc:  # an unknown name, or no LLVM / CUDA library on this machine
        raise InputError(f"--variant {args.variant!r} cannot be used here ({exc}); use one of "
                         f"{mi.variants()}") from None
    if args.default:
        path = targets.write_default_target(resolution=args.resolution, spp=args.spp,
                                            seed=args.seed)
        print(path)
        return 0
    if args.layouts is not None:
        for path in targets.write_layout_targets(args.out, args.layouts,
                                                 resolution=args.resolution, spp=args.spp,
                                                 seed=args.seed, overwrite=args.overwrite):
            print(path)
        return 0
    for path in targets.write_held_out_targets(args.out, args.n, resolution=args.resolution,
                                               spp=args.spp, seed=args.seed, start=args.start):
        print(path)
    return 0
