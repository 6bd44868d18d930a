"""``dessin demo``: the whole doll loop against the built-in simulated doll.

The simulator (sim/dxlsim) starts in-process on a pty with the reference doll
(26 XL330-M288 and the button board running the firmware's C core). A
scripted hand bends the torque-off doll into a paper scenario and presses the
button; the host runs the real loop (:class:`dessin.doll.session.Session`) over
the pty with the real dynamixel-sdk: read, optimize (LED busy), safe motion,
verify; the hand presses again to release. The report gives each stage's
time, the joint-torque reduction, the contacts used and every joint's
arrival error. Files go to ``--out``: the captured and suggested poses, the
history, report.json, and before/after pictures (``dessin render``).
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from dessin import atomic
from dessin.arguments import METHOD_HELP, SEED_HELP
from dessin.model import scene as doll_scene
from dessin.doll.description import load_doll
from dessin.optimize.methods import METHODS
from dessin.doll.history import History
from dessin.model.pose import load_pose, scenario_names

# The simulator, the bus client and the session are imported by run(), so `--help` starts fast.
if TYPE_CHECKING:
    from dessin.doll.simulated import SimDoll

EXIT_FAULT = 3


def register(sub) -> None:
    p = sub.add_parser("demo", help="the whole loop on the built-in simulated doll: pose, press, suggestion, move")
    p.add_argument("--scenario", default="pose3", help="the paper scenario the hand poses the doll into (default pose3)")
    p.add_argument("--method", default="fast", choices=METHODS, help=METHOD_HELP)
    p.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    p.add_argument("--out", default="demo-output", help="folder for poses, history, report and pictures (default demo-output/)")
    p.set_defaults(func=run)


class Hand:
    """The user's hand in the demo: presses the button when the host asks for it."""

    def __init__(self, sim: SimDoll):
        self.sim = sim
        self.asked = threading.Event()
        self.presses = 0

    def log(self, message: str) -> None:
        print(f"  host: {message}", flush=True)
        if "press" in message:
            threading.Thread(target=self._press, daemon=True).start()

    def _press(self) -> None:
        time.sleep(0.3)  # the user takes a moment
        self.presses += 1
        print(f"  hand: presses the button ({'capture' if self.presses == 1 else 'release'})", flush=True)
        self.sim.bus.press_button()


def _pictures(out: Path) -> list[str]:
    made = []
    for name in ("before", "after"):
        png = out / f"{name}.png"
        p = subprocess.run([sys.executable, "-m", "dessin", "render", str(out / f"{name}.json"), "-o", str(png)],
                           capture_output=True, text=True)
        if p.returncode == 0:
            made.append(str(png))
        else:
            print(f"  (no {name} picture: {p.stderr.strip().splitlines()[-1] if p.stderr.strip() else 'render failed'})")
    return made


def run(args) -> int:
    from dessin.doll.bus import DollFault, open_doll_bus
    from dessin.doll.link import DollLink
    from dessin.doll.session import Session
    from dessin.doll.simulated import SimDoll

    if args.scenario not in scenario_names() and not Path(args.scenario).exists():
        from dessin.errors import UserError

        raise UserError(f"--scenario {args.scenario!r}: not a shipped scenario ({', '.join(scenario_names())}) nor a pose file")
    out = atomic.make_folder(args.out)
    doll = load_doll()
    scenario = load_pose(args.scenario)
    scene = doll_scene.resolve(args.scenario)
    history = History(out / "history.jsonl")
    t0 = time.perf_counter()
    with SimDoll(doll) as sim:
        print(f"simulated doll on {sim.port}: {len(doll.servos)} x {doll.servos[0].model} + button board {doll.button_id}")
        posed = sim.pose(scenario.joints)
        print(f"  hand: bends the doll into {args.scenario} ({len(posed['posed'])} servos)")
        t = time.perf_counter()
        bus = open_doll_bus(sim.port, doll)
        t_connect = time.perf_counter() - t
        hand = Hand(sim)
        link = DollLink(bus, doll)
        session = Session(link, history, scene, method=args.method, seed=args.seed, log=hand.log)
        try:
            reports = session.run(cycles=1)
        except DollFault as e:
            print(f"dessin: error: {e}; torque is off", file=sys.stderr)
            return EXIT_FAULT
        finally:
            bus.close()
        reads = _read_rate(sim, doll)
    report = reports[0]
    report.captured.save(out / "before.json")
    report.suggested.save(out / "after.json")

    print()
    print(f"dessin demo: {args.scenario} on the simulated doll (real dynamixel-sdk over {sim.port})")
    print(f"  {'connect (ping 27 devices)':<22} {t_connect * 1000:8.1f} ms")
    for line in report.lines():
        print(line)
    r = report.suggested.report
    print(f"optimizer: {r.get('method')} in the doll's own {len(doll.servos)} servo angles + the root, {r.get('evaluations')} evaluations")
    print(f"pose read-back over the pty: {reads:.0f} Hz")
    pictures = _pictures(out)
    summary = {
        "scenario": args.scenario,
        "stages_s": report.stages_s,
        "connect_s": t_connect,
        "press_to_first_motion_s": report.press_to_first_motion_s,
        "torque_reduction_pct": r.get("torque_reduction_pct"),
        "objective_before": r.get("objective_before"),
        "objective_after": r.get("objective_after"),
        "contacts": [c.body for c in report.captured.contacts],
        "arrival_error_deg": report.move.joint_error_deg,
        "hold_current_ma": report.move.hold_current_ma,
        "goal_current_cap_ma": report.move.current_cap_ma,
        "read_back_hz": reads,
        "total_s": time.perf_counter() - t0,
        "pictures": pictures,
    }
    atomic.write_json(out / "report.json", summary)
    print(f"files: {out}/before.json, after.json, history.jsonl, report.json" + (", " + ", ".join(Path(p).name for p in pictures) if pictures else ""))
    return 0


def _read_rate(sim: SimDoll, doll, n: int = 30) -> float:
    """Pose read-backs per second (Sync Read of every servo and the board, decoded to ZXY)."""
    from dessin.doll.bus import open_doll_bus
    from dessin.doll.link import DollLink
    from dessin.doll.drive_settings import configure

    bus = open_doll_bus(sim.port, doll)
    try:
        link = DollLink(bus, doll)
        link.torque(False)
        configure(link)
        t = time.perf_counter()
        for _ in range(n):
            link.joints(link.read().angles)
        return n / (time.perf_counter() - t)
    finally:
        bus.close()
