"""The view's benchmark: headless render times and the window's frame rate.

    python -m dessin.benchmarks.render [--json FILE] [--repeats N] [--no-window]

Prints a table and (with ``--json``) writes the numbers atomically. Measured
in one run, side by side:

- EGL context creation (once per process);
- building the scene (pose1 with a changed copy as the suggestion: ghost,
  statics arrows, effort colours);
- a 1280x720 headless picture, shaded and outline, each from drawing to the
  pixels in memory (``Renderer.image``: draw, smooth, read back), and the
  same plus PNG encoding; the target is < 100 ms after context creation;
- a baseline in the same context (clear + read back of 1280x720), so the
  ratio picture / baseline does not depend on how loaded the machine is;
- the glfw window under ``xvfb-run`` (``dessin view --demo --frames N``):
  frames per second with the pose changing every frame, without and with the
  background suggester; the target is >= 30 fps.

The machine's load average is recorded with the numbers: on a shared
software renderer (llvmpipe) the times scale with the CPU left over.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path


TARGET_RENDER_MS = 100.0
TARGET_FPS = 30.0
SIZE = (1280, 720)


def _times(f, repeats: int) -> list[float]:
    f()  # warm: shader variants, buffers
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        out.append((time.perf_counter() - t) * 1000.0)
    return out


def _row(name: str, ms: list[float], target: float | None = None) -> dict:
    row = {"name": name, "min_ms": min(ms), "median_ms": statistics.median(ms), "max_ms": max(ms), "n": len(ms)}
    if target is not None:
        row["target_ms"] = target
        row["meets_target"] = row["median_ms"] < target
    return row


def headless(repeats: int) -> tuple[list[dict], dict]:
    from dessin.view import png
    from dessin.view.picture import camera_for, scene_for
    from dessin.model.pose import load_pose
    from dessin.view.render import Renderer, headless as egl

    t = time.perf_counter()
    ctx = egl()
    context_s = time.perf_counter() - t
    renderer = Renderer(ctx)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pose = load_pose("pose1")
    suggested = pose.with_angles(joints=pose.joints * 0.8)
    scene = scene_for(pose, suggested)
    cam = camera_for(scene, "three-quarter", SIZE)

    rows = [_row("scene build (pose1 + suggestion, statics)", _times(lambda: scene_for(pose, suggested), max(3, repeats // 4)))]
    rows.append(_row("three-quarter view chosen round the figure", _times(lambda: camera_for(scene, "three-quarter", SIZE), max(3, repeats // 4))))
    fbo = ctx.framebuffer([ctx.renderbuffer(SIZE, 4)])

    def baseline():
        fbo.use()
        fbo.clear(1.0, 1.0, 1.0, 1.0)
        fbo.read(components=3, alignment=1)

    rows.append(_row("baseline: clear + read back 1280x720", _times(baseline, repeats)))
    images = {}
    for style in ("shaded", "outline"):
        ms = _times(lambda: images.__setitem__(style, renderer.image(scene, cam, SIZE, style)), repeats)
        rows.append(_row(f"render 1280x720 {style} (to pixels)", ms, TARGET_RENDER_MS))
    rows.append(_row("PNG encode 1280x720 shaded", _times(lambda: png.encode(images["shaded"]), max(3, repeats // 2))))
    info = {"context_creation_s": context_s, "renderer": ctx.info.get("GL_RENDERER", "?")}
    ctx.release()
    return rows, info


def window(frames: int) -> list[dict]:
    xvfb = shutil.which("xvfb-run")
    if xvfb is None:
        return [{"name": "window (xvfb-run missing)", "skipped": True}]
    dessin = Path(sys.executable).with_name("dessin")
    out = []
    for label, extra in (
        ("window 1280x720, pose changing each frame", ["--no-suggest"]),
        ("window 1280x720, + background suggester", []),
        ("window 960x540, pose changing each frame", ["--no-suggest", "--size", "960x540"]),
    ):
        cmd = [xvfb, "-a", "-s", "-screen 0 1280x800x24", str(dessin), "view", "pose1", "--demo", "--frames", str(frames), "--size", "1280x720", *extra]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        m = re.search(r"(\d+) frames in ([\d.]+) s: ([\d.]+) fps \(render scale ([\d.]+), smoothing (on|off)\)", r.stderr)
        if not m:
            out.append({"name": label, "error": r.stderr.strip().splitlines()[-1:] or ["no output"]})
            continue
        fps = float(m.group(3))
        out.append({"name": label, "fps": fps, "frames": int(m.group(1)), "render_scale": float(m.group(4)), "smoothing": m.group(5) == "on", "target_fps": TARGET_FPS, "meets_target": fps >= TARGET_FPS})
    return out


def table(result: dict) -> str:
    lines = [f"renderer: {result['renderer']}   EGL context creation: {result['context_creation_s'] * 1000:.0f} ms   load average: {result['load_average']}"]
    lines.append(f"{'measure':48s} {'min':>9s} {'median':>9s} {'max':>9s}  target")
    for r in result["headless"]:
        tgt = "" if "target_ms" not in r else f"< {r['target_ms']:.0f} ms {'ok' if r['meets_target'] else 'MISSED'}"
        lines.append(f"{r['name']:48s} {r['min_ms']:8.1f}  {r['median_ms']:8.1f}  {r['max_ms']:8.1f}   {tgt}")
    base = next(r for r in result["headless"] if r["name"].startswith("baseline"))["median_ms"]
    for r in result["headless"]:
        if r["name"].startswith("render"):
            lines.append(f"  ratio {r['name'][7:]:40s} / baseline: {r['median_ms'] / base:.1f}x")
    for r in result["window"]:
        if "fps" in r:
            lines.append(f"{r['name']:48s} {r['fps']:8.1f} fps (smoothing {'on' if r['smoothing'] else 'off'})  >= {r['target_fps']:.0f} fps {'ok' if r['meets_target'] else 'MISSED'}")
        else:
            lines.append(f"{r['name']:48s} {r.get('error', 'skipped')}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dessin.benchmarks.render", description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--frames", type=int, default=150, help="window frames per measurement")
    ap.add_argument("--no-window", action="store_true")
    args = ap.parse_args(argv)
    if args.json:
        from dessin import atomic
        from dessin.errors import UserError

        try:
            atomic.check_writable(args.json)
        except UserError as e:
            print(f"render_bench: error: {e}", file=sys.stderr)
            return 2
    load_before = os.getloadavg()
    rows, info = headless(args.repeats)
    result = {**info, "headless": rows, "window": [] if args.no_window else window(args.frames)}
    result["load_average"] = [round(v, 2) for v in (load_before[0], os.getloadavg()[0])]
    print(table(result))
    if args.json:
        from dessin import atomic

        atomic.write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
