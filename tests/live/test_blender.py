"""The Blender add-on in real Blender (the bpy wheel, .venv-blender) against a real `dessin serve --sim`:
installs from the zip, follows the simulated doll (bone heads at the BVH export's joint centres, as
Blender's own BVH importer places them), suggests as `dessin optimize` does, keyframes, and sends an
edited armature to the doll."""

from __future__ import annotations

import subprocess
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from serve_proc import DESSIN, Blender, Serve, env

MM = 0.001


def dessin(tmp_path, *args) -> None:
    subprocess.run(DESSIN + list(args), check=True, env=env(tmp_path), capture_output=True, text=True)


def worst(a: dict, b: dict) -> float:
    assert set(a) == set(b)
    return max(float(np.linalg.norm(np.subtract(a[k], b[k]))) for k in a)


@pytest.fixture
def rig(tmp_path):
    serve = Serve(tmp_path, "--sim", "--address", "127.0.0.1:0")
    blender = Blender(tmp_path)
    yield serve, blender
    blender.close()
    serve.close()


def bvh_of(tmp_path, blender, pose_file) -> dict:
    bvh = pose_file.with_suffix(".bvh")
    dessin(tmp_path, "export", "bvh", str(pose_file), "-o", str(bvh))
    return blender("bvh_heads", path=str(bvh))["heads"]


def test_addon_follows_suggests_keyframes_and_sends(tmp_path, rig):
    serve, blender = rig
    addon = tmp_path / "dessin_blender.zip"
    dessin(tmp_path, "blender-addon", "-o", str(addon))
    installed = blender("install", zip=str(addon))
    assert installed["enabled"] and installed["panel"], installed

    connected = blender("connect", address=serve.address)
    assert connected["result"] == ["FINISHED"], connected
    assert connected["timer"] and 0 <= connected["interval"] <= 1 / 30 + 1e-9  # sync at 30 Hz or more while connected
    assert {"dessin", "dessin mesh"} <= set(connected["objects"])

    followed = {}
    for scenario in ("pose3", "pose6"):
        assert serve.control(f"pose {scenario}")["event"] == "posed"
        time.sleep(0.3)  # the serve process reads the doll 50 times a second
        served = tmp_path / f"{scenario}.json"
        dessin(tmp_path, "read", "--serve", serve.address, "-o", str(served))
        followed[scenario] = blender("sync")["heads"]
        assert worst(followed[scenario], bvh_of(tmp_path, blender, served)) <= 5 * MM, scenario
    assert worst(followed["pose3"], followed["pose6"]) > 0.1  # two poses, really different

    skin = blender("skin")
    assert skin["parent"] == "dessin" and skin["modifier"] == ["dessin"]
    assert len(skin["groups"]) == 19 and skin["weights"] == [1.0]
    assert skin["worst_m"] < 1e-4  # every vertex moves rigidly with its body's bone

    suggested = blender("suggest")
    assert suggested["result"] == ["FINISHED"]
    optimized = tmp_path / "optimized.json"
    dessin(tmp_path, "optimize", str(tmp_path / "pose6.json"), "-o", str(optimized))
    assert worst(suggested["heads"], bvh_of(tmp_path, blender, optimized)) <= 5 * MM
    assert worst(suggested["heads"], followed["pose6"]) > 5 * MM  # the suggestion is not the input

    first = blender("keyframe")
    assert first["result"] == ["FINISHED"] and first["next"] == first["frame"] + 10

    # The artist bends the left arm and the right leg (axes the doll has servos for) and sends it.
    edits = {"upper_arm_l": [0, 40, -20], "forearm_l": [0, 0, -60], "thigh_r": [10, 0, -35], "shank_r": [0, 0, 45]}
    local = {body: Rotation.from_euler("ZXY", zxy, degrees=True).as_matrix().tolist() for body, zxy in edits.items()}
    sent = blender("edit_send", local=local)
    assert sent["result"] == ["FINISHED"]
    world = {k: np.array(v) for k, v in sent["world"].items()}
    second = blender("keyframe")
    assert second["frame"] == first["next"]

    from dessin.model.body import default_model

    model = default_model()
    servo_joints = {"abdomen", "thorax", "neck", "head", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r",
                    "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r"}
    wanted = {}
    for j, joint in enumerate(model.joint_names):
        body, parent = model.body_names[j + 1], model.body_names[model.parent[j + 1]]
        wanted[joint] = world[parent].T @ world[body]
    for body, m in local.items():  # Blender shows the edit
        joint = model.joint_names[model.body_index(body) - 1]
        assert np.allclose(wanted[joint], m, atol=1e-4), body

    def error_deg() -> dict:
        state = serve.control("state")["pose"]["joints"]
        out = {}
        for joint in servo_joints:
            doll = Rotation.from_euler("ZXY", state[joint], degrees=True)
            out[joint] = float(np.rad2deg((doll.inv() * Rotation.from_matrix(wanted[joint])).magnitude()))
        return out

    deadline = time.monotonic() + 60
    while max(error_deg().values()) > 2.0 and time.monotonic() < deadline:
        time.sleep(0.2)  # safe motion: the largest move at the doll's speed cap
    errors = error_deg()
    assert max(errors.values()) <= 2.0, errors

    back = blender("frame", n=first["frame"])  # the action plays the first keyframe back
    assert worst(back["heads"], followed["pose6"]) <= 1 * MM
