"""Import a warpquad USD stage into Blender (the bpy module) and print what Blender made of it, as JSON.

Run it with a Python that has bpy (`pip install bpy`; bpy 5.0 is built for Python 3.11
and pins numpy < 2, so keep it in its own environment), not necessarily warpquad's:

    python tools/blender_check.py STAGE.usd [--track Dog_hand_set/pelvis RealDog/Hips ...]

It imports the stage with bpy.ops.wm.usd_import (set_frame_range on), then reports the
scene's frame rate and frame range, every object (name, type, parent), and for each
--track PARENT/NAME object its world position [m] at the first, middle and last frame.
tests/test_blender.py runs it and checks the numbers against the stage read with pxr.
"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage")
    ap.add_argument("--track", nargs="*", default=[], help="objects as PARENT/NAME (Blender adds .001 to repeats)")
    args = ap.parse_args(argv)
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.wm.usd_import(filepath=args.stage, set_frame_range=True)
    scene = bpy.context.scene
    objects = {o.name: o for o in bpy.data.objects}
    out = {
        "blender": bpy.app.version_string,
        "result": sorted(result),
        "fps": scene.render.fps,
        "fps_base": scene.render.fps_base,
        "frame_start": scene.frame_start,
        "frame_end": scene.frame_end,
        "objects": [[o.name, o.type, o.parent.name if o.parent else None] for o in objects.values()],
        "tracks": {},
    }
    frames = sorted({scene.frame_start, (scene.frame_start + scene.frame_end) // 2, scene.frame_end})
    wanted = {}
    for spec in args.track:
        parent, _, name = spec.rpartition("/")
        hit = [
            o
            for o in objects.values()
            if o.name.split(".")[0] == name and (o.parent.name.split(".")[0] if o.parent else "") == parent
        ]
        wanted[spec] = hit[0] if hit else None
    for spec in wanted:
        out["tracks"][spec] = [] if wanted[spec] is not None else None
    for f in frames:
        scene.frame_set(f)
        for spec, obj in wanted.items():
            if obj is not None:
                out["tracks"][spec].append([f, *map(float, obj.matrix_world.translation)])
    print("BLENDER_CHECK " + json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
