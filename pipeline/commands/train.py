"""``sln train``: train 3D-SLN or the GCN ablation on the procedural training split."""
from __future__ import annotations

import argparse
import sys

HELP = "train 3D-SLN (--model sln) or the GCN baseline (--model gcn); writes a checkpoint"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", choices=("sln", "gcn"), default="sln")
    parser.add_argument("--iters", type=int, default=20000, help="optimizer steps (default 20000)")
    parser.add_argument("--batch", type=int, default=128, help="rooms per step (default 128)")
    parser.add_argument("--lr", type=float, default=1e-4,
                        help="peak Adam learning rate, cosine-decayed (default 1e-4, the paper's)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None,
                        help="checkpoint path (default scenes/checkpoints/<model>.pt)")
    parser.add_argument("--state", default=None,
                        help="resumable training state (default runs/<out name>.state.pt)")
    parser.add_argument("--resume", default=None, metavar="STATE",
                        help="continue from a training state file")
    parser.add_argument("--init-from", default=None, metavar="CHECKPOINT",
                        help="start from this checkpoint's weights (new optimizer and schedule)")
    parser.add_argument("--device", default="cpu", help="torch device (cpu, cuda); default cpu")
    parser.add_argument("--max-minutes", type=float, default=None,
                        help="stop after this much wall time (the learning rate decays to it)")
    parser.add_argument("--precision", choices=("float32", "bfloat16"), default="float32",
                        help="autocast precision of the graph convolutions (bfloat16: ~2x faster "
                             "on CPUs with AMX/AVX512-BF16)")
    parser.add_argument("--val-every", type=int, default=250, help="validate every N steps")
    parser.add_argument("--val-graphs", type=int, default=300, help="validation graphs")
    parser.add_argument("--kl-weight", type=float, default=0.1, help="KL weight (default 0.1)")
    parser.add_argument("--kl-warmup", type=float, default=0.3,
                        help="fraction of the run over which the KL weight ramps up from 0")
    parser.add_argument("--fit-rooms", type=int, default=8000,
                        help="training rooms whose encoder means give the fitted prior")
    parser.add_argument("--save-every-minutes", type=float, default=5.0,
                        help="write checkpoint and state this often")
    parser.add_argument("--train-rooms", type=int, default=None,
                        help="use only the first N training rooms (default: the whole split)")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    parser.add_argument("--box-coding", choices=("metric", "room"), default="metric",
                        help="metric: per-class sizes in metres (default); room: the paper's "
                             "room-normalized boxes")
    parser.add_argument("--subgraph-fraction", type=float, default=0.5,
                        help="share of training rooms cut to a random subset of objects")
    parser.add_argument("--dense-fraction", type=float, default=0.15,
                        help="share of training graphs relating every pair")
    parser.add_argument("--max-partners", type=int, default=3,
                        help="most random partners per object in the other graphs")
    parser.add_argument("--neighbour-fraction", type=float, default=0.0,
                        help="share of graphs relating each object to a near neighbour, as "
                             "people write them (default 0)")
    parser.add_argument("--free-bits", type=float, default=0.05,
                        help="KL free bits, nats per latent dimension (0: off)")
    parser.add_argument("--geometry-weight", type=float, default=1.0,
                        help="weight of the relation / non-penetration / room / size hinges")
    parser.add_argument("--contact-weight", type=float, default=4.0,
                        help="factor on the touching / on / inside / surrounding hinges")
    parser.add_argument("--collision-factor", type=float, default=1.0,
                        help="factor on the non-penetration hinge (1: the geometry weight)")
    parser.add_argument("--pair-layers", type=int, default=None,
                        help="all-pairs placement layers after the decoder's box head (default: "
                             "0, or the --init-from checkpoint's; more can be added to it)")
    parser.add_argument("--unrelated-collision-factor", type=float, default=1.0,
                        help="further factor on the non-penetration hinge of pairs the graph "
                             "does not relate (1: like every pair)")
    parser.add_argument("--unrelated-clearance", type=float, default=0.0,
                        help="metres that pairs the graph does not relate keep apart in plan")
    parser.add_argument("--relative-weight", type=float, default=0.0,
                        help="weight of the term matching related pairs' footprint gaps to "
                             "the ground truth's on the posterior decode (0: off)")
    parser.add_argument("--ceiling-weight", type=float, default=0.0,
                        help="weight of the term holding the tops of hanging lamps at the "
                             "ceiling on posterior and prior decodes (0: off)")
    parser.add_argument("--diversity-weight", type=float, default=0.0,
                        help="weight of the mode-seeking term on pairs of prior samples (0: off)")
    parser.add_argument("--diversity-margin", type=float, default=0.15,
                        help="plan distance (fraction of the room) the term asks two samples' "
                             "objects to keep apart")
    parser.add_argument("--prior-latents", choices=("normal", "aggregate"), default="normal",
                        help="latents of the prior samples the hinges and the diversity term "
                             "see: N(0, I), or the batch's posterior latents shuffled among "
                             "its objects (what the fitted prior of sampling approximates)")
    parser.add_argument("--no-prior-geometry", action="store_true",
                        help="apply the hinges to posterior decodes only, not to prior samples")
    parser.add_argument("--wall-weight", type=float, default=0.0,
                        help="weight of the term holding wall furniture's back at the wall on "
                             "posterior and prior decodes (0: off)")
    parser.add_argument("--wall-reach", type=float, default=0.0,
                        help="with --wall-weight: on prior decodes pull only furniture whose "
                             "back is within this many metres of its wall (0: all of it)")
    parser.add_argument("--variety-rooms", type=int, default=0,
                        help="extra training rooms with the generator's variety arrangements "
                             "(rug under the whole bed or at its foot, plant beside furniture); "
                             "default 0")
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    import torch

    from ..errors import InputError
    from ..generator.checkpoint import CHECKPOINT_DIR
    from ..generator.train import TrainSettings, train

    if args.threads is not None:
        if args.threads < 1:
            raise InputError(f"--threads: must be >= 1, got {args.threads}")
        torch.set_num_threads(args.threads)
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        raise InputError(f"--device {args.device}: CUDA is not available here; use --device cpu")
    settings = TrainSettings(model=args.model, iters=args.iters, batch_size=args.batch,
                             lr=args.lr, seed=args.seed, max_minutes=args.max_minutes,
                             precision=args.precision, val_every=args.val_every,
                             val_graphs=args.val_graphs, fit_rooms=args.fit_rooms,
                             save_every_minutes=args.save_every_minutes,
                             kl_weight=args.kl_weight, kl_warmup_fraction=args.kl_warmup,
                             box_coding=args.box_coding,
                             subgraph_fraction=args.subgraph_fraction,
                             dense_fraction=args.dense_fraction, max_partners=args.max_partners,
                             neighbour_fraction=args.neighbour_fraction,
                             free_bits=args.free_bits, geometry_weight=args.geometry_weight,
                             geometry_prior_samples=not args.no_prior_geometry,
                             prior_latents=args.prior_latents,
                             contact_weight=args.contact_weight,
                             collision_factor=args.collision_factor,
                             unrelated_collision_factor=args.unrelated_collision_factor,
                             unrelated_clearance=args.unrelated_clearance,
                             diversity_weight=args.diversity_weight,
                             diversity_margin=args.diversity_margin,
                             relative_weight=args.relative_weight,
                             ceiling_weight=args.ceiling_weight,
                             wall_weight=args.wall_weight, wall_reach=args.wall_reach,
                             variety_rooms=args.variety_rooms,
                             model_kwargs=(None if args.pair_layers is None
                                           else {"pair_layers": args.pair_layers}))
    out = Path(args.out) if args.out else CHECKPOINT_DIR / f"{args.model}.pt"
    train_layouts = None
    if args.train_rooms is not None:
        from ..data import dataset

        if args.train_rooms < 1:
            raise InputError(f"--train-rooms: must be >= 1, got {args.train_rooms}")
        train_layouts = dataset.load_split("train", args.train_rooms)
    result = train(settings, out=out, state=args.state, resume=args.resume,
                   init_from=args.init_from, device=args.device,
                   train_layouts=train_layouts, progress=not args.no_progress,
                   log=lambda line: print(line, file=sys.stderr, flush=True),
                   command="sln train " + " ".join(sys.argv[2:] if sys.argv[1:2] == ["train"]
                                                   else sys.argv[1:]))
    v = result.validation
    print(f"wrote {result.checkpoint_path} ({result.iterations} iterations, "
          f"{result.wall_time_s / 60:.1f} min); validation accuracy {v.accuracy:.4f} "
          f"({v.accuracy_with_room:.4f} with __in_room__ edges) on {v.num_graphs} graphs")
    return 0
