#!/usr/bin/env python3
"""A fitted model on a sphere and a plane in Mitsuba 3 (pip install mitsuba), under a point light.

    python mitsuba_scene.py MODEL.btfm [--out scene.png] [--size 192x144] [--spp 16] [--repeat 2]

The BSDF is btf_srbf.mitsuba's (scalar_rgb: one numpy evaluation per sample, so keep the image small).
"""
import argparse

import mitsuba as mi

mi.set_variant("scalar_rgb")
import btf_srbf.mitsuba  # noqa: E402

btf_srbf.mitsuba.register()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("--out", default="scene.png")
    parser.add_argument("--size", default="192x144")
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--repeat", type=float, default=2.0)
    args = parser.parse_args()
    width, height = (int(x) for x in args.size.lower().split("x"))
    material = {"type": "btf_srbf", "filename": args.model, "repeat": args.repeat}
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 3},
        "sensor": {"type": "perspective", "fov": 40,
                   "to_world": mi.ScalarTransform4f.look_at(origin=[0, -4.2, 2.6], target=[0, 0, 0.35], up=[0, 0, 1]),
                   "film": {"type": "hdrfilm", "width": width, "height": height},
                   "sampler": {"type": "independent", "sample_count": args.spp}},
        "plane": {"type": "rectangle", "to_world": mi.ScalarTransform4f.scale([2.2, 2.2, 1]), "bsdf": material},
        "sphere": {"type": "sphere", "center": [0, 0, 0.6], "radius": 0.6, "bsdf": material},
        "light": {"type": "point", "position": [1.5, -1.8, 3.0], "intensity": {"type": "rgb", "value": 9.0}},
    })
    image = mi.render(scene)
    mi.util.write_bitmap(args.out, image)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
