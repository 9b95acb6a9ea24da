"""The CiA 402 decoders of the fuzz campaign: the emulated drives' CAN frames, the client's
received frames and its SDO exchanges."""

from __future__ import annotations

import json
import logging
import math
import random
import struct
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fuzz.campaign import Decoder, Hidden, Input, Tally, extreme, mutate_bytes


def _cia402() -> Any:
    """The CiA 402 modules, imported when a CiA 402 decoder runs (python-can, canopen)."""
    import can

    from firmware_iface.cia402 import Cia402Client, Cia402Emulator, JointScaling, codec, default_joints, od
    from firmware_iface.cia402.errors import Cia402Error
    from hal.clock import ManualClock

    return can, Cia402Client, Cia402Emulator, JointScaling, ManualClock, codec, default_joints, od, Cia402Error


class SwallowedExceptions(logging.Handler):
    """Records the exceptions a library logs instead of raising (canopen's SDO server does)."""

    def __init__(self) -> None:
        super().__init__(logging.ERROR)
        self.caught: list[BaseException] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.exc_info and record.exc_info[1] is not None:
            self.caught.append(record.exc_info[1])

    def __enter__(self) -> SwallowedExceptions:
        self.logger = logging.getLogger("canopen")
        self.propagate = self.logger.propagate
        self.logger.addHandler(self)
        self.logger.propagate = False  # counted here, not printed 100,000 times
        return self

    def __exit__(self, *exc: object) -> None:
        self.logger.removeHandler(self)
        self.logger.propagate = self.propagate


def od_entries() -> list[tuple[int, int, int, bool]]:
    """(index, subindex, size in bytes, signed) of every variable of the emulated drive."""
    od = _cia402()[7]
    sizes = {od.INTEGER8: (1, True), od.INTEGER16: (2, True), od.INTEGER32: (4, True),
             od.UNSIGNED8: (1, False), od.UNSIGNED16: (2, False), od.UNSIGNED32: (4, False)}
    return [(obj.index, e.subindex, *sizes[e.data_type]) for obj in od.OBJECTS for e in obj.entries]


MAPPINGS = (0x60400010, 0x607A0020, 0x60410010, 0x60640020, 0x10010008, 0x60600008, 0x60810020,
            0x603F0010, 0x60650020, 0x10000020, 0x60400008, 0x607A0040, 0x20000020, 0)
CONTROLWORDS = (0x00, 0x06, 0x07, 0x0F, 0x1F, 0x5F, 0x10F, 0x80, 0x02, 0x0B, 0x3F, 0xFFFF)


class CanFrames:
    """Frames a CANopen device or host receives: valid, mutated, well-formed with extreme values."""

    def __init__(self, nodes: tuple[int, ...]) -> None:
        self.nodes = nodes
        self.entries = od_entries()
        self.codec = _cia402()[5]

    def value(self, rng: random.Random, size: int, signed: bool) -> bytes:
        raw = extreme(rng, size)
        if rng.random() < 0.2:
            raw = rng.choice((1, 2, 8, 16, 100, 1000, 2000, 10000, 50000)) & ((1 << (8 * size)) - 1)
        return raw.to_bytes(size, "little")

    def sdo_request(self, rng: random.Random) -> bytes:
        index, sub, size, signed = rng.choice(self.entries) if rng.random() < 0.9 else \
            (rng.choice((0x2000, 0x6040, 0x1F00, 0xFFFF, rng.randrange(0x10000))), rng.randrange(256), 4, False)
        kind = rng.randrange(10)
        head = struct.pack("<HB", index, sub)
        if index in (0x1600, 0x1A00) and sub and rng.random() < 0.7:
            payload = rng.choice(MAPPINGS).to_bytes(4, "little")
            return bytes([0x23]) + head + payload
        if index in (0x1400, 0x1800) and sub == 1 and rng.random() < 0.7:
            base = 0x200 if index == 0x1400 else 0x180
            cob = (base + rng.choice(self.nodes)) | rng.choice((0, 0, 0x80000000, 0x40000000, 0x20000000))
            return bytes([0x23]) + head + cob.to_bytes(4, "little")
        if kind <= 3:  # expedited download with the size given (the usual write)
            width = size if rng.random() < 0.8 else rng.choice((1, 2, 3, 4))
            return bytes([0x23 | (4 - width) << 2]) + head + self.value(rng, width, signed).ljust(4, b"\0")
        if kind == 4:
            return bytes([0x22]) + head + rng.randbytes(4)
        if kind == 5:
            return bytes([0x21]) + head + struct.pack("<I", rng.choice((0, 1, 4, 7, 8, 100, 0xFFFFFFFF)))
        if kind == 6:  # a download segment
            return bytes([rng.choice((0x00, 0x10)) | rng.randrange(8) << 1 | rng.randrange(2)]) + rng.randbytes(7)
        if kind == 7:
            return bytes([0x40]) + head + bytes(4)
        if kind == 8:
            return bytes([rng.choice((0x60, 0x70, 0xA0, 0xA4, 0xC0, 0xC4, 0xC6, 0x80))]) + head + rng.randbytes(4)
        return rng.randbytes(8)

    def well_formed(self, rng: random.Random) -> tuple[int, bytes]:
        node = rng.choice(self.nodes) if rng.random() < 0.9 else rng.choice((0, 3, 127))
        kind = rng.randrange(6)
        if kind == 0:
            command = rng.choice(tuple(self.codec.NMT_COMMANDS) + (rng.randrange(256),))
            return 0, bytes([command, rng.choice((0, node))])
        if kind in (1, 2):
            return 0x600 + node, self.sdo_request(rng)
        if kind == 3:
            cw = rng.choice(CONTROLWORDS)
            target = self.value(rng, 4, True)
            return 0x200 + node, struct.pack("<H", cw) + target
        if kind == 4:
            return 0x700 + rng.choice((0x7F, node)), bytes([rng.choice((0x05, 0x05, 0x7F, 0x04, 0x00, 0x85))])
        return 0x700 + node, bytes([0x05])

    def session(self, rng: random.Random) -> list[tuple[int, bytes]]:
        """A host's bring-up and a move, with extreme values slipped in."""
        node = rng.choice(self.nodes)
        sdo = 0x600 + node

        def write(index: int, sub: int, value: int, size: int = 4) -> tuple[int, bytes]:
            return sdo, bytes([0x23 | (4 - size) << 2]) + struct.pack("<HB", index, sub) + \
                (value & ((1 << (8 * size)) - 1)).to_bytes(size, "little").ljust(4, b"\0")

        frames = [(0, bytes([0x01, node]))] if rng.random() < 0.7 else []
        for _ in range(rng.randint(0, 3)):
            index, sub, size = rng.choice(((0x6081, 0, 4), (0x6083, 0, 4), (0x6084, 0, 4), (0x607D, 1, 4),
                                           (0x607D, 2, 4), (0x6065, 0, 4), (0x1017, 0, 2), (0x1016, 1, 4),
                                           (0x1800, 5, 2)))
            frames.append(write(index, sub, extreme(rng, size), size))
        frames.append(write(0x6060, 0, 1, 1))
        for cw in (0x06, 0x07, 0x0F):
            frames.append(write(0x6040, 0, cw, 2))
        for _ in range(rng.randint(1, 3)):
            frames.append(write(0x607A, 0, extreme(rng, 4)))
            frames.append(write(0x6040, 0, rng.choice((0x1F, 0x5F, 0x11F)), 2))
            frames.append(write(0x6040, 0, 0x0F, 2))
        if rng.random() < 0.5:  # the same over the RPDO
            frames.append((0x200 + node, struct.pack("<H", 0x1F) + extreme(rng, 4).to_bytes(4, "little")))
        return frames

    def burst(self, rng: random.Random) -> tuple[list[tuple[int, bytes]], str]:
        family = rng.randrange(6)
        if family == 0:
            return [(rng.randrange(0x800), rng.randbytes(rng.choice((0, 1, 2, 6, 8, rng.randint(0, 8)))))
                    for _ in range(rng.randint(1, 6))], "random frames"
        if family == 1:
            out = []
            for _ in range(rng.randint(1, 6)):
                can_id, data = self.well_formed(rng)
                data = mutate_bytes(rng, data)
                if rng.random() < 0.2:
                    can_id ^= 1 << rng.randrange(11)
                out.append((can_id, data))
            return out, "mutated valid frames"
        if family == 2:
            return [self.well_formed(rng) for _ in range(rng.randint(1, 6))], "well-formed, extreme values"
        if family == 3:
            return self.session(rng), "bring-up and moves, extreme values"
        if family == 4:
            can_id, data = self.well_formed(rng)
            return [(can_id, data[:rng.randint(0, len(data))] + rng.randbytes(rng.choice((0, 0, 1, 4))))], \
                "valid id, wrong length"
        bases = (0x080, 0x100, 0x180, 0x280, 0x380, 0x480, 0x580, 0x7E5, 0x7E4)
        return [(rng.choice(bases) + rng.choice((0, *self.nodes)), rng.randbytes(rng.randint(0, 8)))
                for _ in range(rng.randint(1, 4))], "frames other nodes send"


def encode_burst(frames: list[tuple[int, bytes]]) -> bytes:
    """A burst as bytes for the report: 2-byte id, 1-byte length, data, per frame."""
    return b"".join(struct.pack("<HB", can_id, len(data)) + data for can_id, data in frames)


class Cia402EmulatorFuzz(Decoder):
    name = "cia402.emulator"
    typed = ()  # on_frame never raises: malformed frames are counted in frame_errors

    def setup(self, work: Path) -> None:
        super().setup(work)
        _, _, Cia402Emulator, _, ManualClock, *_ = _cia402()
        self.inner_typed = (_cia402()[8],)
        self.channel = f"fuzz-{uuid.uuid4().hex[:8]}"
        self.swallowed = SwallowedExceptions().__enter__()
        self.emulator = Cia402Emulator(node_ids=(1, 2), channel=self.channel, clock=ManualClock(),
                                       initial_positions={1: 1000, 2: -1000}).start()
        self.frames = CanFrames((1, 2))

    def generate(self, rng: random.Random, i: int) -> Input:
        frames, family = self.frames.burst(rng)
        dt = rng.choice((0.0, 0.0, 0.0, 0.005, 0.005, 0.02, 0.1))
        return Input((frames, dt), family, encode_burst(frames))

    def run(self, item: Input) -> str:
        frames, dt = item.payload
        errors = self.emulator.frame_errors
        self.swallowed.caught.clear()
        for can_id, data in frames:
            self.emulator.on_frame(can_id, data)
        if dt:
            self.emulator.advance(dt)
        if self.swallowed.caught:
            raise Hidden(self.swallowed.caught[0], "swallowed by canopen's SDO server, which answers a general abort")
        return "typed" if self.emulator.frame_errors > errors else "accepted"

    def teardown(self, tally: Tally, rng: random.Random) -> None:
        can, *_ = _cia402()
        od = _cia402()[7]
        try:
            bus = can.Bus(interface="virtual", channel=self.channel, receive_own_messages=False)
            try:
                tally.notes.append(self._check(can, bus, od))
            finally:
                bus.shutdown()
        finally:
            self.emulator.stop()
            self.swallowed.__exit__()

    def _check(self, can: Any, bus: Any, od: Any) -> str:
        def expect(can_id: int, data: bytes, want_id: int, timeout: float = 1.0) -> bytes | None:
            bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                msg = bus.recv(0.05)
                if msg is not None and msg.arbitration_id == want_id:
                    return bytes(msg.data)
            return None

        boot = expect(0x000, bytes([0x81, 0]), 0x701)
        if boot != b"\x00":
            return f"serving: no boot-up of node 1 after an NMT reset (got {boot!r})"
        for node in (1, 2):
            reply = expect(0x600 + node, struct.pack("<BHB4x", 0x40, 0x1000, 0), 0x580 + node)
            want = struct.pack("<BHBI", 0x43, 0x1000, 0, od.DEVICE_TYPE)
            if reply != want:
                return f"serving: node {node} answered an upload of 0x1000 with {reply!r}, expected {want!r}"
            reply = expect(0x600 + node, struct.pack("<BHB4x", 0x40, 0x6041, 0), 0x580 + node)
            if reply is None or reply[:4] != struct.pack("<BHB", 0x4B, 0x6041, 0):
                return f"serving: node {node} answered an upload of the statusword with {reply!r}"
        return (f"serving: OK, after the fuzz ({self.emulator.frame_errors} frames counted as errors) both "
                f"drives booted on an NMT reset and answered SDO uploads of 0x1000 and 0x6041 on the bus")



STATUSWORDS = (0x0237, 0x1237, 0x0637, 0x0233, 0x0231, 0x0250, 0x0240, 0x0208, 0x0218, 0x021F, 0x0000, 0xFFFF)


def client_frames(rng: random.Random, nodes: tuple[int, ...], host: int,
                  codec: Any) -> tuple[list[tuple[int, bytes]], str]:
    """What a host can receive: TPDOs, EMCY, heartbeats, stray SDO responses, echoes, anything."""
    out = []
    kinds = ("tpdo", "emcy", "heartbeat", "sdo", "echo", "random")
    family = rng.choice((*kinds, "mutated", "mix"))
    for _ in range(rng.randint(1, 4)):
        kind = family if family not in ("mix", "mutated") else rng.choice(kinds)
        node = rng.choice(nodes) if rng.random() < 0.9 else rng.choice((0, 7, 0x7F))
        if kind == "tpdo":
            word = rng.choice(STATUSWORDS) if rng.random() < 0.7 else rng.randrange(0x10000)
            frame = (0x180 + node, struct.pack("<H", word) + extreme(rng, 4).to_bytes(4, "little"))
        elif kind == "emcy":
            code = rng.choice((0x0000, 0x0001, 0x2310, 0x8611, 0x8130, 0x8210, 0xFF00, rng.randrange(0x10000)))
            frame = (0x080 + node, codec.encode_emcy(code, rng.randrange(256), rng.randbytes(rng.randint(0, 5))))
        elif kind == "heartbeat":
            frame = (0x700 + node, bytes([rng.choice((0x00, 0x04, 0x05, 0x05, 0x7F, 0x85, 0xFF, rng.randrange(256)))]))
        elif kind == "sdo":
            frame = (0x580 + node, rng.randbytes(8))
        elif kind == "echo":
            frame = rng.choice(((0x000, bytes([0x01, 0])), (0x200 + node, rng.randbytes(6)),
                                (0x600 + node, rng.randbytes(8)), (0x700 + host, bytes([0x05]))))
        else:
            frame = (rng.randrange(0x800), rng.randbytes(rng.randint(0, 8)))
        if family == "mutated" or rng.random() < 0.1:
            frame = (frame[0], mutate_bytes(rng, frame[1]))
        out.append(frame)
    return out, family


class Cia402ClientFrames(Decoder):
    name = "cia402.client.frames"

    def setup(self, work: Path) -> None:
        super().setup(work)
        _, _, Cia402Emulator, JointScaling, _, codec, default_joints, _, Cia402Error = _cia402()
        self.typed = self.inner_typed = (Cia402Error,)
        self.swallowed = SwallowedExceptions().__enter__()
        self.codec = codec
        scaling = JointScaling(counts_per_rev=4096, gear_ratio=100.0)
        self.joints = default_joints(scaling)
        start = {1: math.radians(70), 2: math.radians(120), 3: 0.0, 4: 0.1, 5: -0.1, 6: 0.2}
        channel = f"fuzz-{uuid.uuid4().hex[:8]}"
        counts = {n: scaling.to_counts(r) for n, r in start.items()}
        self.emulator = Cia402Emulator(channel=channel, initial_positions=counts)
        self.emulator.start()
        # The suite's own quick-timeout client, imported rather than copied.
        from tests.firmware_iface.cia402_helpers import FastClient

        self.client = FastClient(self.joints, interface="virtual", channel=channel)
        self.client.start()
        self.nodes = tuple(j.node_id for j in self.joints)

    def generate(self, rng: random.Random, i: int) -> Input:
        frames, family = client_frames(rng, self.nodes, self.client.HOST_NODE_ID, self.codec)
        return Input(frames, family, encode_burst(frames))

    def run(self, item: Input) -> str:
        client = self.client
        errors = client.frame_errors
        typed = False
        for can_id, data in item.payload:
            client.network.notify(can_id, bytearray(data), time.time())
        for _ in range(50):
            try:
                client.check()
                break
            except self.typed:
                typed = True
        try:
            client.read()
            client.state("j1")
        except self.typed:
            typed = True
        if self.swallowed.caught:
            raise Hidden(self.swallowed.caught.pop(0), "logged by canopen instead of raised")
        return "typed" if typed or client.frame_errors > errors else "accepted"

    def teardown(self, tally: Tally, rng: random.Random) -> None:
        client = self.client
        try:
            time.sleep(0.5)  # the drives' own TPDOs and heartbeats bring the client's view back
            for _ in range(10_000):
                try:
                    client.check()
                    break
                except self.typed:
                    pass
            target = math.radians(80)
            reached = client.move_to("j1", target, timeout=5.0)
            if abs(reached - target) > math.radians(0.5):
                tally.notes.append(f"serving: j1 reached {math.degrees(reached):.2f} deg, told 80 deg")
            else:
                tally.notes.append(f"serving: OK, after the fuzz ({client.frame_errors} frames screened out, "
                                   f"{len(client.error_log)} errors reported) j1 moved to 80 deg and read back "
                                   f"{math.degrees(reached):.2f} deg")
        finally:
            client.close()
            self.emulator.stop()
            self.swallowed.__exit__()


class ScriptedResponses:
    """Answers each SDO request with the next scripted response, made from the request."""

    def __init__(self, sizes: dict[tuple[int, int], int]) -> None:
        self.sizes = sizes
        self.script: list[tuple[str, int]] = []
        self.notify: Callable[[int, bytes], None] | None = None
        self.toggle = 0

    def __call__(self, msg: Any) -> None:
        can_id, request = msg.arbitration_id, bytes(msg.data)
        if not 0x600 < can_id < 0x680 or not request or request[0] & 0xE0 == 0x80 or not self.script:
            return  # not an SDO request, an abort (never answered), or the script is over
        kind, seed = self.script.pop(0)
        rng = random.Random(seed)
        node = can_id - 0x600
        reply_id = 0x580 + node
        valid = self.valid(request, rng)
        if kind == "silence":
            return
        if kind == "valid":
            data = valid
        elif kind == "segmented":
            size = rng.choice((0, 1, 2, 4, 7, 8, 100, 0xFFFFFFFF))
            data = bytes([0x41]) + request[1:4] + struct.pack("<I", size) if request[0] & 0xE0 == 0x40 else valid
        elif kind == "no-size":
            data = bytes([0x42]) + request[1:4] + rng.randbytes(4)
        elif kind == "abort":
            code = rng.choice((0x06020000, 0x06090011, 0x08000000, 0x05040000, rng.getrandbits(32)))
            data = bytes([0x80]) + request[1:4] + struct.pack("<I", code)
        elif kind == "mutated":
            data = mutate_bytes(rng, valid)
        elif kind == "random":
            data = rng.randbytes(8)
        elif kind == "wrong-index":
            data = valid[:1] + rng.randbytes(3) + valid[4:]
        elif kind == "wrong-length":
            data = valid[:rng.randint(0, 7)] if rng.random() < 0.5 else valid + rng.randbytes(rng.randint(1, 4))
        elif kind == "wrong-node":
            reply_id = 0x580 + rng.choice((1, 2, 3, 4, 5, 6, 7, 0x7F))
            data = valid
        elif kind == "command":
            data = bytes([rng.randrange(256)]) + valid[1:]
        else:  # "twice": this reply and a stale copy for the next request
            data = valid
            self.notify(reply_id, data)
        self.notify(reply_id, data)

    def valid(self, request: bytes, rng: random.Random) -> bytes:
        command = request[0] & 0xE0
        if command == 0x40:  # upload initiate: expedited with the size of the variable
            index, sub = struct.unpack_from("<HB", request, 1)
            size = self.sizes.get((index, sub), 4)
            value = extreme(rng, size).to_bytes(size, "little").ljust(4, b"\0")
            return bytes([0x43 | (4 - size) << 2]) + request[1:4] + value
        if command == 0x60:  # upload segment: a last segment of random bytes
            n = rng.randint(0, 7)
            return bytes([request[0] & 0x10 | (7 - n) << 1 | rng.choice((1, 1, 0))]) + rng.randbytes(n).ljust(7, b"\0")
        if command == 0x20:  # download initiate
            return bytes([0x60]) + request[1:4] + bytes(4)
        if command == 0x00:  # download segment
            return bytes([0x20 | request[0] & 0x10]) + bytes(7)
        return rng.randbytes(8)


SDO_KINDS = ("valid", "valid", "valid", "segmented", "no-size", "abort", "mutated", "mutated", "random",
             "wrong-index", "wrong-length", "wrong-node", "command", "twice", "silence")


class Cia402ClientSdo(Decoder):
    name = "cia402.client.sdo"

    def setup(self, work: Path) -> None:
        super().setup(work)
        can, Cia402Client, _, JointScaling, _, _, default_joints, _, Cia402Error = _cia402()
        self.typed = self.inner_typed = (Cia402Error,)
        self.swallowed = SwallowedExceptions().__enter__()

        class ScriptBus(can.BusABC):
            """A bus whose every sent frame goes to `on_send`; nothing is ever received."""

            def __init__(self) -> None:
                super().__init__(channel="fuzz-script")
                self.channel_info = "scripted SDO responses"
                self.on_send: Callable[[Any], None] | None = None

            def send(self, msg: Any, timeout: float | None = None) -> None:
                if self.on_send is not None:
                    self.on_send(msg)

            def _recv_internal(self, timeout: float | None) -> tuple[None, bool]:
                time.sleep(min(0.05 if timeout is None else timeout, 0.05))
                return None, False

        self.bus = ScriptBus()
        sizes = {(i, s): size for i, s, size, _ in od_entries()}
        self.responses = ScriptedResponses(sizes)
        self.joints = default_joints(JointScaling(counts_per_rev=4096, gear_ratio=100.0))
        self.client = Cia402Client(self.joints, bus=self.bus, host_heartbeat="manual",
                                   timeouts={"SDO_TIMEOUT": 0.0005, "SDO_ATTEMPTS": 2})
        self.client.connect()
        self.responses.notify = lambda can_id, data: self.client.network.notify(can_id, bytearray(data), time.time())
        self.bus.on_send = self.responses

    def generate(self, rng: random.Random, i: int) -> Input:
        op = rng.choice((("identity", rng.choice(self.joints).name), ("state", rng.choice(self.joints).name),
                         ("positions",), ("read", rng.choice((0x1000, 0x6502, 0x1017, 0x6061, 0x6064, 0x6041, 0x1018))),
                         ("write", rng.choice(((0x6040, 0, 0x0F), (0x607A, 0, -5), (0x1017, 0, 50), (0x6060, 0, 1))))))
        script = [(rng.choice(SDO_KINDS), rng.getrandbits(32)) for _ in range(rng.randint(1, 8))]
        raw = json.dumps([op, script]).encode()
        return Input((op, script), f"{op[0]}: {script[0][0]} first", raw)

    def run(self, item: Input) -> str:
        op, script = item.payload
        self.responses.script = list(script)
        client = self.client
        if op[0] == "identity":
            client.identity(op[1])
        elif op[0] == "state":
            client.state(op[1])
        elif op[0] == "positions":
            client.read()
        elif op[0] == "read":
            client.sdo.read(1, op[1], 1 if op[1] == 0x1018 else 0)
        else:
            client.sdo.write(1, *op[1])
        if self.swallowed.caught:
            raise Hidden(self.swallowed.caught.pop(0), "logged by canopen instead of raised")
        return "accepted"

    def teardown(self, tally: Tally, rng: random.Random) -> None:
        self.client.close()
        self.bus.shutdown()
        self.swallowed.__exit__()


