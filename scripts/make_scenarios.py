"""Rebuild the six shipped scenarios (host/dessin/data/scenarios/pose*.json), the paper's Figure 4.

Each pose is hand-chosen base angles plus a small least-squares solve for the
parts that must touch: soles flat on z = 0, palms on the desk / the wall,
within the ranges of motion. Run: .venv/bin/python scripts/make_scenarios.py
"""
import json, sys, numpy as np
from scipy.optimize import least_squares
from dessin.model.body import default_model
from dessin.model.kinematics import forward
m = default_model()
D = np.deg2rad
AX = {"z": 0, "x": 1, "y": 2}

def frames(root, rot, J):
    return forward(m, root, D(rot), D(J))

def build(base, root, rot, free, resid):
    """free: list of ('root', k) or (joint, axis); resid(f) -> residual vector."""
    J = np.zeros((18, 3))
    for n, v in base.items():
        J[m.joint_index(n)] = v
    root = np.array(root, float)
    def unpack(x):
        JJ = J.copy(); rr = root.copy()
        for v, (n, a) in zip(x, free):
            if n == "root": rr[a] = v
            else: JJ[m.joint_index(n), AX[a]] = v
        return rr, JJ
    x0, lo, hi = [], [], []
    for n, a in free:
        if n == "root":
            x0.append(root[a]); lo.append(-5); hi.append(5)
        else:
            j = m.joint_index(n); k = AX[a]
            x0.append(J[j, k]); r = np.rad2deg(m.joint_range[j, k])
            lo.append(r[0] + 0.5); hi.append(r[1] - 0.5)
    x0 = np.clip(x0, lo, hi)
    def fun(x):
        rr, JJ = unpack(x)
        return resid(frames(rr, rot, JJ))
    sol = least_squares(fun, x0, bounds=(lo, hi), xtol=1e-12, ftol=1e-12, gtol=1e-12)
    rr, JJ = unpack(sol.x)
    print("residual", np.round(sol.fun, 3), file=sys.stderr)
    return rr, JJ

def pt(f, body, name):
    return f.point(m.body_index(body), m.points[body][name])[0]
def sole(f, foot, z=0.0):
    return np.array([pt(f, foot, k)[2] - z for k in m.points[foot]])
def axis(f, body, local, target, w=1.0):
    return w * (f.rotation[0, m.body_index(body)] @ np.array(local, float) - np.array(target, float))
def palm_n(hand):  # palm normal in the hand frame (palms face the thighs in the zero pose)
    return [0, -1, 0] if hand.endswith("_l") else [0, 1, 0]

def doc(name, title, root, rot, J, contacts, targets=(), loads=()):
    d = {"format": "dessin.pose/1", "name": title,
         "root": {"position": [round(float(v), 5) for v in root], "rotation": [float(v) for v in rot]},
         "joints": {n: [round(float(v), 3) + 0.0 for v in J[i]] for i, n in enumerate(m.joint_names) if np.any(J[i] != 0)},
         "contacts": contacts, "targets": list(targets), "loads": list(loads)}
    return d
out = {}
FEET = lambda f: np.concatenate([sole(f, "foot_l"), sole(f, "foot_r")])
floor = lambda b, w=1000: {"body": b, "normal": [0, 0, 1], "weight": w}

# 1: leaning on a desk with both hands, legs thrown back: the hands carry the weight.
rot = [0, 0, 25]
base = {"abdomen": [0, 0, 10], "thorax": [0, 0, 10], "neck": [0, 0, -15], "head": [0, 0, -15],
        "shoulder_l": [0, 8, -75], "shoulder_r": [0, -8, -75], "elbow_l": [-80, 0, -5], "elbow_r": [80, 0, -5],
        "wrist_l": [0, 40, 0], "wrist_r": [0, -40, 0],
        "hip_l": [0, 3, -8], "hip_r": [0, -3, -8], "ankle_l": [0, 0, -15], "ankle_r": [0, 0, -15]}
TILT = [np.sin(D(8)), 0, -np.cos(D(8))]  # fingers 8 degrees up: the heel of the hand bears on the desk
def r1(f):
    hl, hr = pt(f, "hand_l", "palm"), pt(f, "hand_r", "palm")
    return np.concatenate([FEET(f), [hl[2] - hr[2]],
        axis(f, "hand_l", palm_n("hand_l"), TILT), axis(f, "hand_r", palm_n("hand_r"), TILT),
        axis(f, "hand_l", [0, 0, -1], [1, 0, 0], 0.05), axis(f, "hand_r", [0, 0, -1], [1, 0, 0], 0.05)])
free = [("root", 2), ("ankle_l", "y"), ("ankle_r", "y"), ("ankle_l", "x"), ("ankle_r", "x"),
        ("elbow_l", "z"), ("elbow_r", "z"), ("wrist_l", "x"), ("wrist_r", "x"), ("wrist_l", "y"), ("wrist_r", "y"), ("shoulder_l", "z"), ("shoulder_r", "z"), ("elbow_l", "y"), ("elbow_r", "y")]
root, J = build(base, [0, 0, 0.8], rot, free, r1)
out["pose1"] = doc("pose1", "1: hands on a desk, feet on the floor (leaning on the hands, legs thrown back)", root, rot, J,
    [{"body": "hand_l", "normal": [0, 0, 1], "weight": 10000}, {"body": "hand_r", "normal": [0, 0, 1], "weight": 10000},
     floor("foot_l"), floor("foot_r")])


STAND = [("root", 2), ("ankle_l", "y"), ("ankle_r", "y"), ("ankle_l", "x"), ("ankle_r", "x")]

# 2: holding a 10 kg box out in front, spine upright and symmetric.
rot = [0, 0, 0]
base = {"shoulder_l": [0, 10, -50], "shoulder_r": [0, -10, -50], "elbow_l": [0, 0, -55], "elbow_r": [0, 0, -55],
        "neck": [0, 0, 5], "hip_l": [0, 2, 0], "hip_r": [0, -2, 0]}
root, J = build(base, [0, 0, 0.8], rot, STAND, FEET)
out["pose2"] = doc("pose2", "2: holding a 10 kg box in front, spine upright", root, rot, J,
    [floor("foot_l"), floor("foot_r")], loads=[{"body": "hand_l", "mass": 5.0}, {"body": "hand_r", "mass": 5.0}])

# 2b: the same box, carried: both hands held where they are (targets in x, y, z), so the
# suggestion keeps the box in front of the body; the paper's pose2 lets the arms drop.
out["pose2b"] = doc("pose2b", "2b: carrying a 10 kg box in front, the hands held in place", root, rot, J,
    [floor("foot_l"), floor("foot_r")],
    targets=[{"body": "hand_l", "axes": [1, 1, 1], "weight": 1000}, {"body": "hand_r", "axes": [1, 1, 1], "weight": 1000}],
    loads=[{"body": "hand_l", "mass": 5.0}, {"body": "hand_r", "mass": 5.0}])

# 3: reaching up with the right hand (held in z), leaning forward off balance.
rot = [0, 0, 10]
base = {"abdomen": [0, -5, 10], "thorax": [0, -5, 5], "shoulder_r": [0, -20, -150], "elbow_r": [0, 0, -10],
        "shoulder_l": [0, 15, -20], "elbow_l": [0, 0, -30], "hip_l": [0, 5, -10], "hip_r": [0, -3, 0],
        "knee_l": [0, 0, 15], "head": [0, 0, -20]}
root, J = build(base, [0, 0, 0.8], rot, STAND + [("ankle_l", "z"), ("ankle_r", "z"), ("knee_r", "y")], FEET)
out["pose3"] = doc("pose3", "3: standing, right hand raised and held in z, leaning forward", root, rot, J,
    [floor("foot_l"), floor("foot_r")], targets=[{"body": "hand_r", "axes": [0, 0, 1], "weight": 1000}])

# 4: right hand on a wall in front, wide stance.
rot = [0, 0, 12]
base = {"shoulder_r": [0, -5, -80], "elbow_r": [60, 0, -20], "wrist_r": [0, 0, 0],
        "shoulder_l": [0, 10, 0], "elbow_l": [0, 0, -15],
        "hip_l": [-10, 22, -5], "hip_r": [10, -22, -5], "ankle_l": [10, -20, 0], "ankle_r": [-10, 20, 0],
        "head": [0, 0, -10]}
def r4(f):
    return np.concatenate([FEET(f), axis(f, "hand_r", palm_n("hand_r"), [1, 0, 0]), axis(f, "hand_r", [0, 0, -1], [0, 0, 1], 0.3)])
root, J = build(base, [0, 0, 0.8], rot, STAND + [("elbow_r", "z"), ("wrist_r", "x"), ("wrist_r", "y"), ("shoulder_r", "z"), ("shoulder_r", "x"), ("elbow_r", "y")], r4)
out["pose4"] = doc("pose4", "4: right hand on a wall in front, feet wide apart", root, rot, J,
    [{"body": "hand_r", "normal": [-1, 0, 0], "weight": 1000}, floor("foot_l"), floor("foot_r")])

# 5: on the right foot, left foot lifted behind (held in x, y, z); the body still centred between the feet.
rot = [0, 0, 0]
base = {"hip_l": [0, 5, 0], "knee_l": [0, 0, 70], "hip_r": [0, -3, 0], "shoulder_l": [0, 20, 0], "shoulder_r": [0, -20, 0],
        "elbow_l": [0, 0, -20], "elbow_r": [0, 0, -20]}
root, J = build(base, [0, 0, 0.8], rot, [("root", 2), ("ankle_r", "y"), ("ankle_r", "x")], lambda f: sole(f, "foot_r"))
out["pose5"] = doc("pose5", "5: standing on the right foot, left foot lifted and held in x, y, z", root, rot, J,
    [floor("foot_r")], targets=[{"body": "foot_l", "axes": [1, 1, 1], "weight": 1000}])

# 6: sitting slumped on a chair: thighs on the seat, shanks against its front, right foot on the floor.
rot = [0, 0, -5]
base = {"hip_l": [0, 3, -85], "hip_r": [0, -3, -85], "knee_l": [0, 0, 110], "knee_r": [0, 0, 90],
        "abdomen": [0, 0, 20], "thorax": [0, 0, 20], "neck": [0, 0, 10], "head": [0, 0, -15],
        "shoulder_l": [0, 5, -20], "shoulder_r": [0, -5, -20], "elbow_l": [0, 0, -60], "elbow_r": [0, 0, -60],
        "ankle_l": [0, 0, 0]}
def r6(f):  # right sole on the floor; the left foot tucked back, hovering 3 cm up (heel and toe level)
    return np.concatenate([sole(f, "foot_r"), 0.1 * np.array([pt(f, "foot_l", "toe")[2] - 0.03, pt(f, "foot_l", "heel_medial")[2] - 0.03])])
root, J = build(base, [0, 0, 0.5], rot, [("root", 2), ("ankle_r", "y"), ("ankle_r", "x"), ("knee_l", "y"), ("ankle_l", "y")], r6)
out["pose6"] = doc("pose6", "6: sitting slumped: thighs and shanks on a chair, right foot on the floor", root, rot, J,
    [floor("foot_r"), floor("thigh_l"), floor("thigh_r"),
     {"body": "shank_l", "normal": [1, 0, 0], "weight": 1000}, {"body": "shank_r", "normal": [1, 0, 0], "weight": 1000}])

import re
from pathlib import Path

FOLDER = Path(__file__).resolve().parent.parent / "host" / "dessin" / "data" / "scenarios"


def _compact(d: dict) -> str:
    s = json.dumps(d, indent=2)
    s = re.sub(r"\[\s+([-0-9.,\s]+?)\s+\]", lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]", s)
    s = re.sub(r"\{\s+(\"body\"[^{}]*?)\s+\}", lambda m: "{" + re.sub(r"\s*\n\s*", " ", m.group(1)) + "}", s)
    return s + "\n"


for k, d in out.items():
    (FOLDER / f"{k}.json").write_text(_compact(d))
