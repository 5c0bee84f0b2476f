#!/usr/bin/env python3
"""pyrender baseline for the panonav render bench: the same GLB, the same six camera poses,
640x480, yfov matching HFOV 79 deg at 4:3. Prints one JSON object on stdout.

Usage: pyrender_panorama.py --glb scene.glb --poses poses.json [--width 640 --height 480]
       [--yfov RAD] [--runs 10] [--warmup 3]
poses.json: a list of 4x4 row-major world_from_camera matrices (glTF/OpenGL camera: x right,
y up, looking along -z), as pyrender expects.
The platform is PYOPENGL_PLATFORM (egl unless set); it must be set before OpenGL is imported.
"""
import argparse
import json
import os
import sys
import time
import traceback


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--glb", required=True)
    ap.add_argument("--poses", required=True)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--yfov", type=float, required=True)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--warmup", type=int, default=3)
    a = ap.parse_args()
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    platform = os.environ["PYOPENGL_PLATFORM"]
    out = {"platform": platform, "ok": False}
    try:
        import numpy as np
        import trimesh
        import pyrender

        out["versions"] = {
            "pyrender": getattr(pyrender, "__version__", "?"),
            "trimesh": trimesh.__version__,
            "numpy": np.__version__,
        }
        t = time.perf_counter()
        tm = trimesh.load(a.glb, force="scene")
        scene = pyrender.Scene.from_trimesh_scene(tm, bg_color=[0, 0, 0, 0], ambient_light=[0.3, 0.3, 0.3])
        out["load_ms"] = (time.perf_counter() - t) * 1e3
        out["triangles"] = int(sum(len(g.faces) for g in tm.geometry.values()))
        poses = [np.array(p, dtype=np.float64).reshape(4, 4) for p in json.load(open(a.poses))]
        cam = pyrender.PerspectiveCamera(yfov=a.yfov, aspectRatio=a.width / a.height, znear=0.05, zfar=100.0)
        cam_node = scene.add(cam, pose=poses[0])
        light = pyrender.DirectionalLight(color=[1.0, 1.0, 1.0], intensity=3.0)
        scene.add(light, pose=poses[0])
        t = time.perf_counter()
        r = pyrender.OffscreenRenderer(a.width, a.height)
        out["context_ms"] = (time.perf_counter() - t) * 1e3
        try:
            from OpenGL import GL

            out["gl_renderer"] = GL.glGetString(GL.GL_RENDERER).decode()
            out["gl_version"] = GL.glGetString(GL.GL_VERSION).decode()
        except Exception as e:  # informational only
            out["gl_renderer"] = f"unknown ({e})"

        def panorama():
            views = []
            for p in poses:
                scene.set_pose(cam_node, p)
                views.append(r.render(scene))  # (colour, depth): both read back
            return views

        for _ in range(a.warmup):
            panorama()
        times = []
        for _ in range(a.runs):
            t = time.perf_counter()
            views = panorama()
            times.append((time.perf_counter() - t) * 1e3)
        times.sort()
        out["runs"] = a.runs
        out["panorama_ms_median"] = times[len(times) // 2]
        out["panorama_ms_min"] = times[0]
        out["panorama_ms_max"] = times[-1]
        h, w = a.height, a.width
        out["centre_depth_m"] = [float(d[h // 2, w // 2]) for _, d in views]
        out["covered_fraction"] = [float((d > 0).mean()) for _, d in views]
        out["mean_rgb"] = [float(c.mean()) for c, _ in views]
        out["ok"] = True
        r.delete()
    except Exception as e:
        out["error"] = f"{type(e).__name__}: {e}"
        out["traceback"] = traceback.format_exc()[-2000:]
    print(json.dumps(out))
    return 0 if out["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
