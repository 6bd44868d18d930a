"""``dessin bench-doll``: the doll loop's benchmark (table on stdout, JSON written atomically).

1. Button press to first servo motion, per shipped scenario: a simulated hand
   bends the simulated doll (in-process, on a pty) into the scenario and
   presses the button; the clock runs from the hand's press to the first
   reading in which a servo has left its start. Between them: the board's
   debounce, the host seeing the new Press Count, the read, the optimizer,
   and the safe-motion set-up (Goal = Present, torque on, profile, goals).
   Then "again": as a user goes on, the hand presses once to release the
   suggestion (the loop waits out the double-press window, while the
   alternatives are searched in the background), bends the doll back into
   the scenario the moment it goes limp and presses; the same clock, from
   that press. Target: median 0.25 s or less over the scenarios, both.
2. Pose read-back rate: `dessin sim` as its own process, the host reading
   every servo and the board in one Sync Read and converting to ZXY, as
   many times as it can for ``--seconds``. Target: 50 Hz or more.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import threading
import time

from dessin import atomic
from dessin.model import scene as doll_scene
from dessin.doll.description import load_doll
from dessin.doll.history import History
from dessin.model.pose import load_pose, scenario_names

# The simulator, the bus client and the session are imported where they run, so `--help` starts fast.

PRESS_TO_MOTION_TARGET_S = 0.25  # issue 9: the NLP leaves the wait to the motion set-up
READ_BACK_TARGET_HZ = 50.0
HAND_S = 0.2  # the hand presses this long after the prompt, or after it has posed the doll
HAND_POLL_S = 0.005


def register(sub) -> None:
    p = sub.add_parser("bench-doll", help="benchmark the doll loop: press to first motion, pose read-back rate")
    p.add_argument("--json", metavar="FILE", default="bench-doll.json", help="where to write the results (default bench-doll.json)")
    p.add_argument("--scenarios", nargs="+", metavar="NAME", help="default: all shipped")
    p.add_argument("--seconds", type=float, default=3.0, help="read-back measurement time")
    p.add_argument("--usb-latency-ms", type=float, default=0.0, metavar="MS",
                   help="the simulated U2D2's FTDI latency timer (Linux default 16; default 0: replies at once)")
    p.set_defaults(func=run)


def press_to_motion(name: str, history_path, usb_latency_ms: float = 0.0) -> dict:
    from dessin.doll.bus import open_doll_bus
    from dessin.doll.link import DollLink
    from dessin.doll.session import Session
    from dessin.doll.simulated import SimDoll

    doll = load_doll()
    with SimDoll(doll, usb_latency_ms=usb_latency_ms) as sim:
        joints = load_pose(name).joints
        sim.pose(joints)
        bus = open_doll_bus(sim.port, doll)
        link = DollLink(bus, doll)
        pressed: list[float] = []  # the presses that start a suggestion

        def press(delay_s=HAND_S, starts=True):
            time.sleep(delay_s)
            if starts:
                pressed.append(time.perf_counter())
            sim.bus.press_button()

        def release_and_pose_again():
            press(starts=False)
            while sim.pose(joints)["held"]:  # the hand feels the doll go limp (torque off) and poses it
                time.sleep(HAND_POLL_S)
            press()

        def log(message):
            if message.startswith("pose the doll") and not pressed:
                threading.Thread(target=press, daemon=True).start()
            elif message.startswith("holding the suggested pose"):
                again = len(pressed) == 1
                threading.Thread(target=release_and_pose_again if again else lambda: press(starts=False),
                                 daemon=True).start()

        session = Session(link, History(history_path), doll_scene.resolve(name), log=log)
        try:
            report, again = session.run(cycles=2)
        finally:
            bus.close()
    first, then = report.move.t_first_motion, again.move.t_first_motion
    return {
        "scenario": name,
        "press_to_first_motion_s": (first - pressed[0]) if first is not None else None,
        "again_press_to_first_motion_s": (then - pressed[1]) if then is not None else None,
        "host_press_to_first_motion_s": report.press_to_first_motion_s,
        "stages_s": report.stages_s,
        "again_stages_s": again.stages_s,
        "torque_reduction_pct": report.suggested.report.get("torque_reduction_pct"),
        "worst_arrival_error_deg": max(report.move.joint_error_deg.values()),
        "worst_hold_current_ma": max(report.move.hold_current_ma.values(), default=0),
        "goal_current_cap_ma": report.move.current_cap_ma,
    }


def read_back(seconds: float, usb_latency_ms: float = 0.0) -> dict:
    """Pose read-backs per second against `dessin sim` running as a separate process."""
    from dessin.doll.bus import open_doll_bus
    from dessin.doll.link import DollLink
    from dessin.doll.drive_settings import configure

    doll = load_doll()
    sim = subprocess.Popen([sys.executable, "-m", "dessin", "sim", "--usb-latency-ms", str(usb_latency_ms)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        port = json.loads(sim.stdout.readline())["port"]
        bus = open_doll_bus(port, doll)
        try:
            link = DollLink(bus, doll)
            link.torque(False)
            configure(link)  # the RAM gains and cap, as the loop runs (the simulator starts set up)
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                link.joints(link.read().angles)
                n += 1
            elapsed = time.perf_counter() - t0
        finally:
            bus.close()
    finally:
        sim.stdin.close()
        sim.wait(timeout=10)
    return {"reads": n, "seconds": elapsed, "hz": n / elapsed, "devices": len(doll.servos) + 1}


def _median(times) -> float:
    times = [t for t in times if t is not None]
    return statistics.median(times) if times else float("nan")


def run(args) -> int:
    import tempfile
    from pathlib import Path

    atomic.check_writable(args.json)
    names = args.scenarios or scenario_names()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            print(f"  {name} ...", file=sys.stderr, flush=True)
            rows.append(press_to_motion(name, Path(tmp) / "history.jsonl", args.usb_latency_ms))
    rb = read_back(args.seconds, args.usb_latency_ms)
    median, again = (_median([r[k] for r in rows]) for k in ("press_to_first_motion_s", "again_press_to_first_motion_s"))
    print(f"{'scenario':<10} {'press->motion':>13} {'again':>8} {'read':>8} {'optimize':>9} {'move':>8} {'reduction':>9} {'arrival':>8} {'hold':>7}")
    for r in rows:
        s = r["stages_s"]
        print(f"{r['scenario']:<10} {r['press_to_first_motion_s'] * 1000:10.0f} ms {r['again_press_to_first_motion_s'] * 1000:5.0f} ms "
              f"{s['read'] * 1000:5.0f} ms "
              f"{s['optimize'] * 1000:6.0f} ms {s['move'] * 1000:5.0f} ms {r['torque_reduction_pct']:9.1f} {r['worst_arrival_error_deg']:6.2f} deg "
              f"{r['worst_hold_current_ma']:4.0f} mA")
    ok1 = max(median, again) <= PRESS_TO_MOTION_TARGET_S
    ok2 = rb["hz"] >= READ_BACK_TARGET_HZ
    print(f"hold: the worst servo's Present Current holding the suggestion (Goal Current cap {rows[0]['goal_current_cap_ma']:.0f} mA)")
    print(f"median press -> first motion: {median * 1000:.0f} ms, again after a release {again * 1000:.0f} ms "
          f"(target <= {PRESS_TO_MOTION_TARGET_S * 1000:.0f} ms: {'met' if ok1 else 'NOT met'})")
    print(f"pose read-back over the pty ({rb['devices']} devices, two processes, USB latency {args.usb_latency_ms:g} ms): "
          f"{rb['hz']:.0f} Hz "
          f"(target >= {READ_BACK_TARGET_HZ:.0f} Hz: {'met' if ok2 else 'NOT met'})")
    result = {"usb_latency_ms": args.usb_latency_ms, "scenarios": rows, "median_press_to_first_motion_s": median,
              "median_again_press_to_first_motion_s": again,
              "press_to_first_motion_target_s": PRESS_TO_MOTION_TARGET_S, "read_back": rb,
              "read_back_target_hz": READ_BACK_TARGET_HZ}
    atomic.write_json(args.json, result)
    print(f"wrote {args.json}")
    return 0
