#!/usr/bin/env python3
"""How well `dessin import bvh` keeps each limb's direction: a table on stdout, JSON to a file.

    .venv/bin/python scripts/retarget_accuracy.py FILE.bvh ... [--frames 50] [-o retarget-accuracy.json]
        [--pictures DIR [--picture-frames 3]]

For every file, ``--frames`` frames spread evenly over the clip are imported
as the command does (the skeleton recognised by its names, axes and scale
detected), and each limb segment's direction (upper arm, forearm, hand,
thigh, shank, foot, both sides; a hand or foot only where the skeleton has a
landmark beyond the wrist or ankle) is compared with the mocap's, both
expressed in a frame built from that skeleton's own pelvis and trunk (Y from
the right hip to the left, Z towards the neck), so the root's orientation
does not count. The table gives per file the median and worst error over all
segments and frames, and each segment's worst.

``--pictures DIR`` writes, for a few frames of each file, the mocap's own
stick figure (its joints as the file places them, seen from the camera's
direction) beside ``dessin render`` of the imported pose, to compare by eye.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dessin import atomic
from dessin.formats import retarget, skeleton
from dessin.model.body import default_model

GOAL_MEDIAN_DEG, GOAL_WORST_DEG = 8.0, 20.0


def measure(path: Path, n_frames: int, model) -> dict:
    sk = skeleton.parse_skeleton(skeleton.read_text(path), str(path))
    src = retarget.analyse(sk, model, where=str(path))
    frames = sorted(set(np.linspace(0, sk.n_frames - 1, min(n_frames, sk.n_frames)).astype(int).tolist()))
    poses = retarget.poses(sk, frames, model=model, where=str(path))
    lms = src.landmarks(frames)
    per_segment: dict[str, list[float]] = {}
    for n, pose in enumerate(poses):
        lm = {k: v[n] for k, v in lms.items()}
        for seg, err in retarget.segment_errors(model, pose, lm).items():
            per_segment.setdefault(seg, []).append(err)
    every = np.concatenate([np.asarray(v) for v in per_segment.values()])
    return {
        "file": str(path),
        "skeleton": src.scheme,
        "units": src.units,
        "up": src.up,
        "mirrored": src.mirrored,
        "channel_orders": sorted({"".join(c[0] for c in ch if c.endswith("rotation")) for ch in sk.channels if ch}),
        "frames": frames,
        "median_deg": float(np.median(every)),
        "worst_deg": float(every.max()),
        "worst_by_segment_deg": {k: float(max(v)) for k, v in per_segment.items()},
        "met": bool(np.median(every) <= GOAL_MEDIAN_DEG and every.max() <= GOAL_WORST_DEG),
    }


def _line(img, a, b, colour, width=3):
    n = int(max(abs(b - a).max(), 1)) * 2
    for t in np.linspace(0, 1, n):
        x, y = (a + t * (b - a)).astype(int)
        img[max(y - width, 0) : y + width, max(x - width, 0) : x + width] = colour


STICKS = [("hip_l", "hip_r"), ("shoulder_l", "shoulder_r"), ("neck", "head"), ("head", "head_top")] + [
    (f"{a}_{s}", f"{b}_{s}")
    for s in "lr"
    for a, b in (("hip", "knee"), ("knee", "ankle"), ("ankle", "toe"), ("ankle", "toe_end"), ("clavicle", "shoulder"), ("shoulder", "elbow"), ("elbow", "wrist"), ("wrist", "hand"))
]


def stick_figure(lm: dict, view: str, size=(640, 720)) -> np.ndarray:
    """The mocap's joints (dessin axes), projected orthographically from the named camera's direction; left side red, right blue."""
    from dessin.view.camera import VIEWS

    eye, up = (np.asarray(v, dtype=float) for v in VIEWS[view])
    fwd = -eye / np.linalg.norm(eye)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    hip_mid = 0.5 * (lm["hip_l"] + lm["hip_r"])
    spine = [hip_mid, lm["abdomen"], lm["thorax"], lm["neck"]]
    pts = {k: np.array([v @ right, v @ up]) for k, v in lm.items()}
    allp = np.array(list(pts.values()))
    lo, hi = allp.min(0), allp.max(0)
    s = 0.8 * min(size[0] / (hi - lo)[0], size[1] / (hi - lo)[1])
    centre = 0.5 * (lo + hi)

    def px(p):
        q = (p - centre) * s
        return np.array([size[0] / 2 + q[0], size[1] / 2 - q[1]])

    img = np.full((size[1], size[0], 3), 255, np.uint8)
    for a, b in zip(spine, spine[1:]):
        _line(img, px(np.array([a @ right, a @ up])), px(np.array([b @ right, b @ up])), (60, 60, 60))
    for a, b in STICKS:
        if a in pts and b in pts:
            colour = (200, 40, 40) if a.endswith("_l") else (40, 70, 200) if a.endswith("_r") else (60, 60, 60)
            _line(img, px(pts[a]), px(pts[b]), colour)
    return img


def pictures(path: Path, out: Path, n: int, model) -> list[Path]:
    from dessin.view import png
    from dessin.view.picture import picture

    sk = skeleton.parse_skeleton(skeleton.read_text(path), str(path))
    src = retarget.analyse(sk, model, where=str(path))
    frames = np.linspace(0, sk.n_frames - 1, n + 2).astype(int)[1:-1].tolist()
    lms = src.landmarks(frames)
    written = []
    for k, (frame, pose) in enumerate(zip(frames, retarget.poses(sk, frames, model=model, where=str(path)))):
        lm = {name: v[k] for name, v in lms.items()}
        view = "side" if k % 2 else "front"
        ours = picture(pose, camera=view, size=(640, 720), statics=False, legend=False)
        both = np.concatenate([stick_figure(lm, view), ours], axis=1)
        dest = out / f"{path.stem}-{frame}-{view}.png"
        png.write(dest, both)
        written.append(dest)
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", type=Path, metavar="FILE.bvh")
    ap.add_argument("--frames", type=int, default=50, help="frames per file, spread over the clip (default 50)")
    ap.add_argument("-o", "--output", default="retarget-accuracy.json")
    ap.add_argument("--pictures", type=Path, metavar="DIR", help="stick figure beside the imported pose, a few frames per file")
    ap.add_argument("--picture-frames", type=int, default=3)
    args = ap.parse_args(argv)
    model = default_model()
    rows = [measure(f, args.frames, model) for f in args.files]
    print(f"{'file':34} {'skeleton':11} {'units':6} {'up':3} {'rotations':10} {'median':>7} {'worst':>7}  worst segment")
    for r in rows:
        seg = max(r["worst_by_segment_deg"], key=r["worst_by_segment_deg"].get)
        print(
            f"{Path(r['file']).name[:34]:34} {r['skeleton']:11} {r['units'][:6]:6} {r['up']:3} {','.join(r['channel_orders'])[:10]:10} "
            f"{r['median_deg']:6.2f}° {r['worst_deg']:6.2f}°  {seg} {'(goal met)' if r['met'] else '(GOAL NOT MET)'}"
        )
        print("    worst per segment: " + ", ".join(f"{k} {v:.1f}" for k, v in r["worst_by_segment_deg"].items()))
    atomic.write_json(args.output, {"goal": {"median_deg": GOAL_MEDIAN_DEG, "worst_deg": GOAL_WORST_DEG}, "files": rows})
    print(f"wrote {args.output}")
    if args.pictures:
        args.pictures.mkdir(parents=True, exist_ok=True)
        for f in args.files:
            for p in pictures(f, args.pictures, args.picture_frames, model):
                print(f"wrote {p}")
    return 0 if all(r["met"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
