#!/usr/bin/env python3
"""Converts a camera of ../shared/peers/render/cameras (millimetres = voxel index x spacing, no origin or direction)
into a verender camera path in index coordinates, optionally moved along its view direction over several frames.

usage: peer_camera.py CAMERA.json SPACING_X,SPACING_Y,SPACING_Z OUT.json [FRAMES] [TRAVEL_MM]
"""
import json
import sys


def main():
    cam = json.load(open(sys.argv[1]))
    sp = [float(v) for v in sys.argv[2].split(",")]
    frames = int(sys.argv[4]) if len(sys.argv) > 4 else 1
    travel = float(sys.argv[5]) if len(sys.argv) > 5 else 0.0
    eye, look, up = cam["eye"], cam["look_at"], cam["up"]
    d = [look[i] - eye[i] for i in range(3)]
    n = sum(v * v for v in d) ** 0.5
    d = [v / n for v in d]
    out = []
    for f in range(frames):
        s = travel * f / max(1, frames - 1)
        e = [eye[i] + s * d[i] for i in range(3)]
        l = [look[i] + s * d[i] for i in range(3)]
        out.append({"eye": [e[i] / sp[i] for i in range(3)], "look_at": [l[i] / sp[i] for i in range(3)],
                    "up": [up[i] / sp[i] for i in range(3)], "fov_deg": cam.get("vfov_deg", 70.0)})
    json.dump({"coordinates": "index", "frames": out}, open(sys.argv[3], "w"), indent=1)


if __name__ == "__main__":
    main()
