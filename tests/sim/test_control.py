"""The JSON-lines control channel, in its own process as ``dessin sim`` runs it."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, PacketHandler, PortHandler

from dxlsim import Bus, PtyServer
from dxlsim.control import ControlChannel


class Channel:
    def __init__(self, *args):
        self.proc = subprocess.Popen([sys.executable, "-m", "dxlsim", *args], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.ready = json.loads(self.proc.stdout.readline())

    def __call__(self, line: str) -> dict:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())


@pytest.fixture
def channel(tmp_path):
    ch = Channel("--servos", "3", "--link", str(tmp_path / "doll"))
    yield ch
    if ch.proc.poll() is None:
        ch.proc.kill()
        ch.proc.wait()


def test_ready_state_hand_and_quit(channel, tmp_path):
    assert channel.ready["event"] == "ready" and channel.ready["port"].startswith("/dev/pts/")
    assert (tmp_path / "doll").resolve() == Path(channel.ready["port"])
    port = PortHandler(str(tmp_path / "doll"))  # the symlink works as a port name
    assert port.openPort()
    ph = PacketHandler(2.0)
    assert ph.write1ByteTxRx(port, 2, 64, 1) == (COMM_SUCCESS, 0)
    state = channel("state")
    assert state["event"] == "state"
    assert [(s["id"], s["model"], s["torque"], s["present"], s["goal"]) for s in state["servos"]] == [
        (1, "XL330-M288", 0, 2048, 2048), (2, "XL330-M288", 1, 2048, 2048), (3, "XL330-M288", 0, 2048, 2048)]
    assert channel("hand 1 90") == {"event": "moved", "id": 1, "present": 3072}
    assert ph.read4ByteTxRx(port, 1, 132)[0] == 3072
    refused = channel("hand 2 90")
    assert refused["event"] == "error" and "holds torque" in refused["message"]
    assert channel("ticks 3 1000")["present"] == 1000
    assert channel("ticks 1 abc") == {"event": "error", "command": "ticks",
                                      "message": "TICKS must be an integer, not 'abc' (usage: ticks ID TICKS)"}
    assert channel("hand x 10")["message"] == "ID must be an integer, not 'x' (usage: hand ID DEGREES)"
    assert channel("fault missing 3")["event"] == "fault"
    assert ph.ping(port, 3)[1] == COMM_RX_TIMEOUT
    assert channel("fault bogus")["event"] == "error"
    assert channel("press")["event"] == "error"  # no board on this bus
    assert channel("nonsense")["event"] == "error"
    assert channel("quit") == {"event": "bye"}
    assert channel.proc.wait(timeout=5) == 0
    port.closePort()
    assert not (tmp_path / "doll").exists()  # the symlink is removed on exit


def test_the_channel_ends_when_input_closes(channel):
    channel.proc.stdin.close()
    assert channel.proc.wait(timeout=5) == 0


def test_press_reaches_the_firmware_board():
    ch = Channel("--servos", "1", "--button", "100")
    try:
        assert ch("press") == {"event": "pressed", "devices": 1}
        board = [d for d in ch("state")["servos"] if d["id"] == 100][0]
        assert board["press_count"] == 1 and board["model_number"] == 5100
    finally:
        ch("quit")
        ch.proc.wait(timeout=5)


def test_embedding_adds_commands_and_state(tmp_path):
    """What ``dessin sim`` does: add ``pose FILE`` and a ``pose`` field in the state reply."""
    bus = Bus.from_models([(1, "XL330-M288")])
    out = io.StringIO()
    with PtyServer(bus) as server:
        ch = ControlChannel(bus, server, inp=io.StringIO("pose a.json\nstate\n"), out=out)
        ch.add_command("pose", lambda args: {"event": "posed", "file": args[0]})
        ch.state_hooks.append(lambda reply: reply.update(pose={"joints": {}}))
        assert ch.run() == 0
        lines = [json.loads(x) for x in out.getvalue().splitlines()]
        assert lines[0] == {"event": "ready", "port": server.port}
    assert lines[1] == {"event": "posed", "file": "a.json"}
    assert lines[2]["pose"] == {"joints": {}} and lines[2]["servos"][0]["id"] == 1
