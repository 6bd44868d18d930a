"""`dessin serve` as a process: loopback without a token, a token elsewhere (a wrong one: one line
and the connection closed), malformed requests answered with an error and the server going on,
`dessin read --serve`, sending to a pose-file source."""

from __future__ import annotations

import json
import signal
import socket
import subprocess

import numpy as np
import pytest

from serve_proc import DESSIN, Serve, env


def lines(sock_file, sock, *requests: bytes) -> list[dict]:
    out = []
    for r in requests:
        sock.sendall(r)
        out.append(json.loads(sock_file.readline()))
    return out


@pytest.fixture
def served(tmp_path):
    s = Serve(tmp_path, "pose3", "--address", "127.0.0.1:0")
    yield s
    s.close()


def test_loopback_needs_no_token_and_malformed_requests_do_not_stop_it(tmp_path, served):
    assert served.ready["token"] is None
    with socket.create_connection((served.host, served.port), timeout=10) as sock:
        f = sock.makefile("rb")
        replies = lines(f, sock, b"not json\n", b"[1, 2]\n", b'{"no": "op"}\n', b'{"op": "fly"}\n',
                        b'{"op": "send", "figure": {"rotations": {"hand_l": [2, 0, 0, 0]}}}\n',
                        b'{"op": "send", "figure": {"rotations": {"tail": [1, 0, 0, 0]}}}\n',
                        b'{"op": "send", "figure": {"root": [0, "a", 1]}}\n',
                        b"\xff\xfe\n", b'{"op": "pose"}\n')
    *errors, pose = replies
    assert all(r["ok"] is False and r["error"] for r in errors), errors
    assert "unit quaternion" in errors[4]["error"] and "unknown body" in errors[5]["error"]
    assert pose["ok"] and pose["pose"]["format"] == "dessin.pose/1"
    with socket.create_connection((served.host, served.port), timeout=10) as sock:  # and a new client too
        assert lines(sock.makefile("rb"), sock, b'{"op": "status"}\n')[0]["ok"]


def test_send_replaces_a_pose_file_source_and_read_serve_writes_it(tmp_path, served):
    from dessin.live.client import Client
    from dessin.model.pose import load_pose

    with Client(served.host, served.port) as c:
        before = c.request("pose")
        fig = before["figure"]
        fig["rotations"]["forearm_l"] = [float(np.cos(0.5)), 0.0, float(-np.sin(0.5)), 0.0]  # elbow y = -1 rad
        c.request("send", figure=fig)
        after = c.request("pose")
    assert after["seq"] == before["seq"] + 1
    out = tmp_path / "served.json"
    subprocess.run(DESSIN + ["read", "--serve", served.address, "-o", str(out)], check=True, env=env(tmp_path))
    pose = load_pose(out)
    expected = load_pose("pose3").joints.copy()
    expected[pose_index("elbow_l")] = [0.0, 0.0, -1.0]
    assert np.allclose(pose.joints, expected, atol=1e-6)


def pose_index(joint: str) -> int:
    from dessin.model.body import default_model

    return default_model().joint_index(joint)


def test_other_addresses_need_the_token_printed_at_start(tmp_path):
    # Listening on every interface, reached through loopback only.
    s = Serve(tmp_path, "pose3", "--address", "0.0.0.0:0")
    try:
        token = s.ready["token"]
        assert token and len(token) >= 16
        for first in (b'{"op": "pose"}\n', b'{"op": "hello", "token": "wrong"}\n', b"garbage\n"):
            with socket.create_connection(("127.0.0.1", s.port), timeout=10) as sock:
                f = sock.makefile("rb")
                sock.sendall(first)
                reply = json.loads(f.readline())
                assert reply["ok"] is False
                assert f.readline() == b""  # closed after one line
        with socket.create_connection(("127.0.0.1", s.port), timeout=10) as sock:
            f = sock.makefile("rb")
            hello, pose = lines(f, sock, json.dumps({"op": "hello", "token": token}).encode() + b"\n", b'{"op": "pose"}\n')
        assert hello["ok"] and hello["format"] == "dessin.live/1" and pose["ok"]
        wrong = subprocess.run(DESSIN + ["read", "--serve", f"127.0.0.1:{s.port}", "--token", "nope"],
                               env=env(tmp_path), capture_output=True, text=True)
        assert wrong.returncode == 2 and wrong.stderr.count("\n") == 1 and "token" in wrong.stderr
    finally:
        err = s.close()
    assert token in err  # printed at start for the user


def test_no_server_is_one_error_line(tmp_path):
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    r = subprocess.run(DESSIN + ["read", "--serve", f"127.0.0.1:{port}"], env=env(tmp_path), capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "dessin serve" in r.stderr


def test_ctrl_c_mid_move_leaves_the_doll_torque_off(tmp_path):
    """`dessin serve --port` on a `dessin sim` pty: a send starts a move, Ctrl-C stops the server,
    and the simulator (its own process) shows every servo torque-off."""
    from dessin.live.client import Client

    sim = subprocess.Popen(DESSIN + ["sim"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env(tmp_path))
    try:
        port = json.loads(sim.stdout.readline())["port"]
        s = Serve(tmp_path, "--port", port, "--address", "127.0.0.1:0")
        with Client(s.host, s.port) as c:
            fig = c.request("pose")["figure"]
            fig["rotations"]["upper_arm_l"] = [float(np.cos(0.7)), float(np.sin(0.7)), 0.0, 0.0]  # 80 degrees out
            assert c.request("send", figure=fig)["moving"] is True
        s.p.send_signal(signal.SIGINT)
        s.p.wait(timeout=30)
        assert s.p.returncode == 130
        sim.stdin.write("state\n")
        sim.stdin.flush()
        servos = json.loads(sim.stdout.readline())["servos"]
        assert servos and not any(sv.get("torque") for sv in servos), servos
    finally:
        sim.stdin.close()
        sim.wait(timeout=30)
