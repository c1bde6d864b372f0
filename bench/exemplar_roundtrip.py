"""Exemplar round trip: render procedural rooms, fit boxes back, compare the relations.

    .venv/bin/python -m bench.exemplar_roundtrip [--rooms 8] [--resolution 128]

Prints, per room, the objects fitted (of those in the room) and the share of object pairs whose
predicate matches the rendered layout's (visible objects only), then the mean.
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rooms", type=int, default=8)
    p.add_argument("--resolution", type=int, default=128)
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--variant", default="llvm_ad_rgb")
    args = p.parse_args(argv)
    import mitsuba as mi

    mi.set_variant(args.variant)
    from pipeline.render.camera import Camera
    from pipeline.apps.exemplar import fit_views, graph_agreement
    from pipeline.data.layout import Layout
    from pipeline.data.procedural import generate_room
    from pipeline.render.renderer import RenderSettings, render_layout

    scores = []
    for seed in range(args.rooms):
        lay = generate_room(seed)
        cam = Camera.for_room(lay.room_size, args.resolution)
        t0 = time.perf_counter()
        views = render_layout(lay, cam, RenderSettings(spp=args.spp, seed=0))
        t1 = time.perf_counter()
        fit = fit_views(views.depth.numpy(), np.asarray(views.labels), cam, lay.room_size,
                        instances=np.asarray(views.instances))
        t2 = time.perf_counter()
        seen = Layout(lay.room_size, tuple(lay.objects[i] for i in fit.source))
        score = graph_agreement(seen, fit.layout)
        scores.append(score)
        print(f"room {seed}: fitted {fit.layout.num_objects}/{lay.num_objects} objects, pair "
              f"agreement {score:.3f} (render {t1 - t0:.1f} s, fit {t2 - t1:.2f} s)")
    print(f"mean pair agreement {np.mean(scores):.3f} over {len(scores)} rooms at "
          f"{args.resolution} px")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
