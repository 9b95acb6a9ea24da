"""`pointing run --live`: a stock WebSocket client speaking Foxglove's WebSocket protocol
subscribes while the run goes on and receives joint and image messages.

The client offers both names of the protocol: foxglove-sdk 0.30 accepts only
`foxglove.sdk.v1`, the name that succeeded `foxglove.websocket.v1` (same messages, same
binary framing); older servers and the Foxglove app's older builds use the first."""

from __future__ import annotations

import json
import re
import struct
import time

import pytest
from websockets.sync.client import connect

from tests.pointing.run_helpers import quick_config, start

pytestmark = pytest.mark.slow

WANTED = ("/arm/joints", "/camera/image")
PROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]


def _port_of(proc, limit: float = 120.0) -> int:
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        assert line or proc.poll() is None, "the run ended before it went live"
        found = re.search(r"live on ws://127\.0\.0\.1:(\d+)", line)
        if found:
            return int(found.group(1))
    raise AssertionError("the run never said where it is live")


def test_a_websocket_client_receives_joint_and_image_messages_while_the_run_goes_on(tmp_path):
    # twenty episodes: the run must outlast the subscription (it is killed once both arrived)
    proc = start("run", "--config", str(quick_config(tmp_path, episodes=20)), "--out", str(tmp_path / "run"),
                 "--live", "--live-port", "0")
    try:
        port = _port_of(proc)
        # foxglove-sdk's server does not answer a client's close frame while the session
        # streams: the client would wait its 10 s close timeout for nothing
        with connect(f"ws://127.0.0.1:{port}", subprotocols=PROTOCOLS, open_timeout=30, close_timeout=1) as ws:
            assert ws.subprotocol in PROTOCOLS
            channels: dict[str, int] = {}
            info = json.loads(ws.recv(timeout=30))
            assert info["op"] == "serverInfo"
            while not set(WANTED) <= set(channels):
                message = json.loads(ws.recv(timeout=30))
                if message["op"] == "advertise":
                    channels.update({c["topic"]: c["id"] for c in message["channels"]})
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": number, "channelId": channels[topic]} for number, topic in enumerate(WANTED)]}))
            seen: dict[int, bytes] = {}
            deadline = time.monotonic() + 120
            while len(seen) < len(WANTED) and time.monotonic() < deadline:
                frame = ws.recv(timeout=60)
                if isinstance(frame, bytes) and frame[0] == 0x01:  # message data
                    subscription, _stamp = struct.unpack_from("<IQ", frame, 1)
                    seen.setdefault(subscription, frame[13:])
        assert set(seen) == {0, 1}, f"only {sorted(seen)} arrived"
        joint = json.loads(seen[0])
        assert joint["kind"] in ("read", "command") and "backend_time_s" in joint
        assert b"jpeg" in seen[1]
    finally:
        proc.kill()  # the process this test started, by its handle
        proc.wait(timeout=60)
