"""The Dynamixel decoders of the fuzz campaign: status and instruction streams, the
emulated chain's byte entry point, and instruction sequences against it."""

from __future__ import annotations

import os
import random
import struct
import threading
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from firmware_iface.dynamixel import protocol
from firmware_iface.dynamixel.control_table import X_SERIES_TABLE
from firmware_iface.dynamixel.emulator import DynamixelChainEmulator
from firmware_iface.dynamixel.errors import DynamixelError
from firmware_iface.dynamixel.protocol import HEADER, Packet, PacketDecoder
from fuzz.campaign import BadReply, Decoder, Hang, Hidden, Input, Tally, chunks, cut_points, extreme, mutate_bytes
from hal.clock import ManualClock as DxlClock

DXL_TOKENS = (HEADER, b"\xff\xff\xfd\xfd", b"\xff\xff\xfd", b"\xfd")
DXL_REGISTERS = tuple(X_SERIES_TABLE.registers.values())
DXL_WRITABLE = tuple(r for r in DXL_REGISTERS if r.access == "RW")


def dxl_id(rng: random.Random, ids: list[int], broadcast: bool = True) -> int:
    r = rng.random()
    if r < 0.7 and ids:
        return rng.choice(ids)
    if r < 0.8 and broadcast:
        return protocol.BROADCAST_ID
    return rng.randint(0, protocol.MAX_ID)


def dxl_address(rng: random.Random) -> tuple[int, int]:
    """(address, length) mostly of real registers, sometimes anywhere."""
    r = rng.random()
    if r < 0.6:
        reg = rng.choice(DXL_REGISTERS)
        return reg.address, reg.size
    if r < 0.8:
        a = rng.choice(DXL_REGISTERS).address
        return a, rng.randint(1, 150)
    return rng.choice((0, rng.randint(0, 200), 0xFFFF, 147, 146)), rng.choice((0, 1, 4, rng.randint(0, 300), 0xFFFF))


def instruction_frame(rng: random.Random, ids: list[int]) -> bytes:
    kind = rng.randrange(11)
    if kind == 0:
        return protocol.ping(dxl_id(rng, ids))
    if kind == 1:
        return protocol.read(dxl_id(rng, ids, broadcast=False), *dxl_address(rng))
    if kind in (2, 3):
        if kind == 2:
            reg = rng.choice(DXL_WRITABLE)
            address, data = reg.address, extreme(rng, reg.size).to_bytes(reg.size, "little")
        else:
            address, length = dxl_address(rng)
            data = rng.randbytes(min(length, 60) or rng.randint(0, 4))
        return protocol.write(dxl_id(rng, ids), address, data)
    if kind == 4:
        return protocol.reboot(dxl_id(rng, ids))
    if kind == 5:
        chosen = [dxl_id(rng, ids, broadcast=False) for _ in range(rng.randint(0, 8))]
        return protocol.sync_read(chosen, *dxl_address(rng))
    if kind == 6:
        address, length = dxl_address(rng)
        length = min(length, 16)
        chosen = {dxl_id(rng, ids, broadcast=False): rng.randbytes(length) for _ in range(rng.randint(0, 6))}
        return protocol.sync_write(address, length, chosen)
    if kind == 7:  # the torque switch and a goal: what moves a joint
        servo = dxl_id(rng, ids)
        if rng.random() < 0.5:
            return protocol.write(servo, 64, bytes([rng.choice((0, 1, 1, 2, 255))]))
        return protocol.write(servo, 116, extreme(rng, 4).to_bytes(4, "little"))
    if kind == 8:  # the group reads and writes beyond sync: bulk, fast sync, fast bulk
        chosen = [dxl_id(rng, ids, broadcast=False) for _ in range(rng.randint(0, 6))]
        r = rng.random()
        if r < 0.3:
            return protocol.sync_read(chosen, *dxl_address(rng), fast=True)
        if r < 0.7:
            return protocol.bulk_read([(i, *dxl_address(rng)) for i in chosen], fast=rng.random() < 0.5)
        return protocol.bulk_write([(i, rng.choice(DXL_WRITABLE).address, rng.randbytes(rng.choice((1, 2, 4))))
                                    for i in chosen])
    if kind == 9:  # reg write and action, factory reset, clear
        servo, r = dxl_id(rng, ids), rng.random()
        if r < 0.35:
            reg = rng.choice(DXL_WRITABLE)
            return protocol.reg_write(servo, reg.address, extreme(rng, reg.size).to_bytes(reg.size, "little"))
        if r < 0.6:
            return protocol.action(servo)
        if r < 0.8:
            return protocol.factory_reset(servo, rng.choice((0xFF, 0x01, 0x02, rng.randrange(256))))
        return protocol.clear_multi_turn(servo)
    instruction = rng.choice((*protocol.INSTRUCTION_NAMES, rng.randrange(256)))
    return protocol.encode_packet(dxl_id(rng, ids), instruction, rng.randbytes(rng.randint(0, 40)))


def status_frame(rng: random.Random, ids: list[int]) -> bytes:
    device = rng.choice(ids) if rng.random() < 0.8 else rng.randint(0, protocol.MAX_ID)
    error = rng.choice((0, 0, 0, 0x80, rng.randint(1, 7), rng.randrange(256)))
    r = rng.random()
    if r < 0.3:
        params = struct.pack("<HB", 1020, 48)
    elif r < 0.7:
        params = rng.randbytes(rng.choice((1, 2, 4, 4, 8, 24)))
    else:
        params = rng.randbytes(rng.randint(0, 60))
    return protocol.status(device, error, params)


def sealed_frame(device: int, body: bytes, length: int | None = None) -> bytes:
    """A frame with a valid CRC around `body` (instruction byte first), length fixed unless given."""
    frame = HEADER + bytes([device]) + struct.pack("<H", len(body) + 2 if length is None else length) + body
    return frame + struct.pack("<H", protocol.crc16(frame))


def random_body(rng: random.Random, instruction: int | None) -> bytes:
    body = bytearray(rng.randbytes(rng.choice((0, 1, 2, 4, 5, 8, rng.randint(0, 80)))))
    for _ in range(rng.choice((0, 0, 1, 3))):  # stuffing sequences in odd places
        at = rng.randint(0, len(body))
        body[at:at] = rng.choice((b"\xff\xff\xfd", b"\xff\xff\xfd\xfd", b"\xff\xff", b"\xfd"))
    first = rng.randrange(256) if instruction is None else instruction
    return bytes([first]) + bytes(body)


def dxl_stream(rng: random.Random, valid: Callable[[], bytes], instructions: tuple[int, ...],
               ids: list[int]) -> tuple[bytes, str]:
    """One input for a Dynamixel decoder, and the family it belongs to."""
    family = rng.randrange(9)
    if family == 0:
        return rng.randbytes(rng.randint(0, 80)), "random bytes"
    if family == 1:
        data = bytearray(rng.randbytes(rng.randint(0, 60)))
        for _ in range(rng.randint(1, 3)):
            at = rng.randint(0, len(data))
            data[at:at] = HEADER
        return bytes(data), "random bytes with headers"
    if family == 2:
        data = b"".join(valid() for _ in range(rng.randint(1, 3)))
        return mutate_bytes(rng, data, tokens=DXL_TOKENS), "mutated valid frames"
    if family == 3:
        device = rng.choice(ids) if rng.random() < 0.8 else rng.randrange(256)
        length = rng.choice((0, 1, 2, 3, 4, 5, 7, 12, 1024, 1025, 0xFFFF, rng.randint(0, 120)))
        tail = rng.randbytes(rng.randint(0, 90))
        return HEADER + bytes([device]) + struct.pack("<H", length) + tail, "valid header, random body"
    if family == 4:
        device = rng.choice(ids) if rng.random() < 0.75 else rng.choice((0xFD, 0xFF, 0xFE, rng.randrange(256)))
        instruction = rng.choice((*instructions, None))
        return sealed_frame(device, random_body(rng, instruction)), "random body under a valid CRC"
    if family == 5:
        frame = valid()
        body = mutate_bytes(rng, frame[7:-2], tokens=DXL_TOKENS)
        length = None if rng.random() < 0.8 else rng.randint(0, 200)
        return sealed_frame(frame[4], body or bytes([rng.randrange(256)]), length), "mutated, length and CRC fixed"
    if family == 6:
        frame = valid()
        body = frame[7:8] + rng.randbytes(len(frame) - 10)
        return sealed_frame(frame[4], body), "sane length, random content, valid CRC"
    if family == 7:
        frames = [valid() for _ in range(rng.randint(1, 4))]
        noise = [rng.randbytes(rng.choice((0, 0, 1, 5))) for _ in frames]
        return b"".join(n + f for n, f in zip(noise, frames)), "valid frames with noise between"
    return valid(), "valid frame"


def pull(decoder: PacketDecoder, chunk: bytes, on_packet: Callable[[Packet], None]) -> bool:
    """Feed one chunk and take every packet; True when a typed error came up. Bounded: every
    call of next_packet must return a packet or consume bytes."""
    decoder.feed(chunk)
    typed = False
    for _ in range(len(chunk) + decoder.pending + 2):
        try:
            packet = decoder.next_packet()
        except DynamixelError:
            typed = True
            continue
        if packet is None:
            return typed
        try:
            on_packet(packet)
        except DynamixelError:
            typed = True
    raise Hang(f"the decoder still holds {decoder.pending} bytes after {len(chunk) + 2} calls")


class DxlStatus(Decoder):
    name = "dxl.status"
    typed = (DynamixelError,)
    IDS = (1, 2, 3, 4, 5, 6)

    def generate(self, rng: random.Random, i: int) -> Input:
        data, family = dxl_stream(rng, lambda: status_frame(rng, list(self.IDS)), (protocol.STATUS,), list(self.IDS))
        return Input((data, cut_points(rng, len(data))), family, data)

    def run(self, item: Input) -> str:
        data, cuts = item.payload
        decoder = PacketDecoder()
        typed = False

        def status(packet: Packet) -> None:
            reply = protocol.decode_status(packet)
            _ = (reply.alert, reply.error_number, bytes(reply.params))
            reply.raise_for_error()

        for chunk in chunks(data, cuts):
            typed |= pull(decoder, chunk, status)
        return "typed" if typed else "accepted"


class DxlInstruction(Decoder):
    name = "dxl.instruction"
    typed = (DynamixelError,)
    IDS = (1, 2, 3, 4, 5, 6)

    def generate(self, rng: random.Random, i: int) -> Input:
        data, family = dxl_stream(rng, lambda: instruction_frame(rng, list(self.IDS)),
                                  tuple(protocol.INSTRUCTION_NAMES), list(self.IDS))
        return Input((data, cut_points(rng, len(data))), family, data)

    def run(self, item: Input) -> str:
        data, cuts = item.payload
        decoder = PacketDecoder()
        typed = False
        for chunk in chunks(data, cuts):
            typed |= pull(decoder, chunk, lambda packet: packet.encode())
        return "typed" if typed else "accepted"


def check_replies(frames: list[bytes]) -> bool:
    """Every frame the chain sent must be one status packet; True when one reports an error."""
    error = False
    for frame in frames:
        decoder = PacketDecoder()
        decoder.feed(frame)
        try:
            packet = decoder.next_packet()
            reply = protocol.decode_status(packet) if packet is not None else None
        except DynamixelError as exc:
            raise BadReply(f"the chain sent {frame.hex(' ')}: {exc}") from None
        if reply is None or decoder.pending:
            raise BadReply(f"the chain sent {frame.hex(' ')}, not one status packet")
        error |= reply.error_number != 0
    return error


class ChainFeeder:
    """Bytes into a chain as its serving thread hands them over; the chain's safety net, when
    it has one, is watched for faults it caught."""

    def __init__(self, chain: DynamixelChainEmulator) -> None:
        self.chain = chain
        self.has_feed = hasattr(chain, "feed")

    def _faults(self) -> int:
        return sum(getattr(self.chain, "handler_faults", Counter()).values())

    def _dropped(self) -> int:
        return getattr(self.chain, "dropped_frames", 0)

    def feed(self, data: bytes) -> tuple[list[bytes], bool]:
        """(frames sent back, whether a mangled frame was dropped)."""
        faults, dropped = self._faults(), self._dropped()
        if self.has_feed:
            frames = list(self.chain.feed(data))
            mangled = self._dropped() > dropped
        else:  # a build before `feed`: the serving loop's own steps
            decoder, frames, mangled = self.chain._decoder, [], False
            decoder.feed(data)
            while True:
                try:
                    packet = decoder.next_packet()
                except DynamixelError:
                    mangled = True
                    continue
                if packet is None:
                    break
                frames += self.chain.handle(packet)
        if self._faults() > faults:
            fault = self.chain.last_handler_fault
            raise Hidden(fault, "caught by the chain's safety net")
        return frames, mangled


class DxlEmulator(Decoder):
    name = "dxl.emulator"
    typed = ()  # nothing may escape the chain
    inner_typed = (DynamixelError,)
    PTY_INPUTS = 2000

    def setup(self, work: Path) -> None:
        super().setup(work)
        self.clock = DxlClock()
        self.chain = DynamixelChainEmulator(ids=range(1, 7), clock=self.clock)
        self.feeder = ChainFeeder(self.chain)

    def ids(self) -> list[int]:
        return sorted({s.id for s in self.chain.servos})

    def generate(self, rng: random.Random, i: int) -> Input:
        ids = self.ids()
        data, family = dxl_stream(rng, lambda: instruction_frame(rng, ids), tuple(protocol.INSTRUCTION_NAMES), ids)
        dt = rng.choice((0.0, 0.0, 1e-9, 1e-6, 1e-3, 0.02, 0.5, 3.0))
        return Input((data, cut_points(rng, len(data)), dt), family, data)

    def run(self, item: Input) -> str:
        data, cuts, dt = item.payload
        self.clock.advance(dt)
        typed = False
        for chunk in chunks(data, cuts):
            frames, mangled = self.feeder.feed(chunk)
            typed |= mangled | check_replies(frames)
        return "typed" if typed else "accepted"

    def teardown(self, tally: Tally, rng: random.Random) -> None:
        tally.notes.append(serve_and_check(self.chain, rng, self.PTY_INPUTS, self.clock))


def serve_and_check(chain: DynamixelChainEmulator, rng: random.Random, inputs: int, clock: DxlClock) -> str:
    """More fuzz through the real pty with the serving thread running, then a client must find
    every servo, and read what the servo holds."""
    from firmware_iface.dynamixel.client import DynamixelClient
    from firmware_iface.dynamixel.errors import ResponseTimeout

    died: list[BaseException] = []
    previous_hook = threading.excepthook

    def hook(args: threading.ExceptHookArgs) -> None:
        died.append(args.exc_value)

    threading.excepthook = hook
    chain.start()
    try:
        fd = os.open(chain.port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            for _ in range(inputs):
                ids = sorted({s.id for s in chain.servos})
                data, _ = dxl_stream(rng, lambda ids=ids: instruction_frame(rng, ids),
                                     tuple(protocol.INSTRUCTION_NAMES), ids)
                try:
                    os.write(fd, data)
                except BlockingIOError:
                    pass
                clock.advance(rng.choice((0.0, 1e-3, 0.1)))
                if rng.random() < 0.05:
                    time.sleep(0.002)
                    try:
                        os.read(fd, 65536)  # replies nobody waits for
                    except BlockingIOError:
                        pass
            before = chain.handled
            time.sleep(0.3)
            while chain.handled != before:  # until the thread has caught up
                before = chain.handled
                time.sleep(0.1)
        finally:
            os.close(fd)
        alive = chain._thread is not None and chain._thread.is_alive()
        if not alive:
            cause = f"{type(died[0]).__name__}: {died[0]}" if died else "no exception seen"
            return f"serving: the thread DIED during {inputs} fuzz inputs through the pty ({cause})"
        faults = sum(getattr(chain, "handler_faults", Counter()).values())
        with DynamixelClient(chain.port, timeout_s=0.2, retries=2) as client:
            found = client.broadcast_ping()
            with chain.lock:
                held_ids = Counter(s.id for s in chain.servos)
            expected = sorted(held_ids)
            if sorted(found) != expected:
                return f"serving: broadcast ping found ids {sorted(found)}, the chain has {expected}"
            # Servos the fuzz gave the same id all answer, one after the other, so a late twin's
            # reply could be taken for the next request's: those are only pinged (above).
            unique = [i for i in expected if held_ids[i] == 1]
            for device_id in unique:
                try:
                    client.reboot(device_id)  # RAM back to defaults (status return level included)
                except (ResponseTimeout, DynamixelError):
                    pass  # a status return level below 2 answers no reboot; it rebooted all the same
                ping = client.ping(device_id)
                model = X_SERIES_TABLE["model_number"].decode(client.read(device_id, 0, 2, allow_alert=True))
                position = X_SERIES_TABLE["present_position"].decode(client.read(device_id, 132, 4, allow_alert=True))
                with chain.lock:
                    held = [(s.get("model_number"), s.get("present_position")) for s in chain.servos
                            if s.id == device_id]
                if ping.model_number != 1020 or (model, position) not in held:
                    return f"serving: id {device_id} answered model {model} position {position}, holds {held}"
        shared = [i for i in expected if held_ids[i] > 1]
        return (f"serving: OK, the thread took {inputs} more fuzz inputs through the pty "
                f"({faults} handler faults counted in all); a client then found ids {expected} by "
                f"broadcast ping, and ids {unique} (the rest, {shared}, each held by several servos after "
                f"id writes) each answered reboot, ping and reads with what the servo holds")
    finally:
        threading.excepthook = previous_hook
        chain.close()


SEQUENCE_ADVANCES = (0.0, 1e-9, 1e-8, 1e-7, 1e-6, 1e-4, 0.005, 0.02, 1.0, 1000.0)


def sequence_steps(rng: random.Random, i: int) -> list[tuple[str, Any]]:
    """Well-formed writes of extreme values, then torque, goals, clock steps and reads."""
    ids = [1, 2]
    if i == 0:  # known: limit registers at 0xFFFFFFFF, then a goal
        return [("frame", protocol.write(1, 48, b"\xff\xff\xff\xff")),
                ("frame", protocol.write(1, 52, b"\xff\xff\xff\xff")),
                ("frame", protocol.write(1, 116, struct.pack("<i", 100)))]
    if i == 1:  # known: a huge profile velocity, then a goal
        return [("frame", protocol.write(1, 112, b"\xff\xff\xff\xff")),
                ("frame", protocol.write(1, 64, b"\x01")),
                ("frame", protocol.write(1, 116, struct.pack("<i", 4000))),
                ("advance", 1e-9), ("frame", protocol.read(1, 128, 8))]
    steps: list[tuple[str, Any]] = []
    for _ in range(rng.randint(1, 5)):
        reg = rng.choice(DXL_WRITABLE)
        value = extreme(rng, reg.size).to_bytes(reg.size, "little")
        device = rng.choice((*ids, protocol.BROADCAST_ID))
        if rng.random() < 0.2:
            steps.append(("frame", protocol.sync_write(reg.address, reg.size, {d: value for d in ids})))
        elif rng.random() < 0.1:  # one write over several registers
            span = rng.randint(reg.size, 40)
            data = bytes(rng.choice((0, 255)) for _ in range(span))
            steps.append(("frame", protocol.write(device, reg.address, data)))
        else:
            steps.append(("frame", protocol.write(device, reg.address, value)))
    if rng.random() < 0.8:
        steps.append(("frame", protocol.write(rng.choice((*ids, protocol.BROADCAST_ID)), 64, b"\x01")))
    for _ in range(rng.randint(1, 4)):
        goal = extreme(rng, 4) if rng.random() < 0.6 else rng.randint(0, 4095)
        if rng.random() < 0.3:
            steps.append(("frame", protocol.sync_write(116, 4, {d: goal.to_bytes(4, "little") for d in ids})))
        else:
            steps.append(("frame", protocol.write(rng.choice(ids), 116, goal.to_bytes(4, "little"))))
        for _ in range(rng.randint(1, 3)):
            steps.append(("advance", rng.choice(SEQUENCE_ADVANCES)))
            r = rng.random()
            if r < 0.4:
                steps.append(("frame", protocol.read(rng.choice(ids), 124, 24)))
            elif r < 0.7:
                steps.append(("frame", protocol.sync_read(ids, 132, 4)))
            elif r < 0.8:
                steps.append(("frame", protocol.reboot(rng.choice(ids))))
            elif r < 0.85:
                steps.append(("hardware_error", rng.choice(ids)))
            else:
                steps.append(("frame", protocol.ping(protocol.BROADCAST_ID)))
    return steps


class DxlSequences(Decoder):
    name = "dxl.sequences"
    typed = ()
    inner_typed = (DynamixelError,)

    def generate(self, rng: random.Random, i: int) -> Input:
        steps = sequence_steps(rng, i)
        raw = b"".join(s[1] if s[0] == "frame" else b"" for s in steps)
        return Input(steps, "known crash sequence" if i < 2 else "extreme writes, then goals", raw)

    def run(self, item: Input) -> str:
        clock = DxlClock()
        chain = DynamixelChainEmulator(ids=(1, 2), clock=clock)
        try:
            feeder = ChainFeeder(chain)
            typed = False
            for kind, value in item.payload:
                if kind == "advance":
                    clock.advance(value)
                elif kind == "hardware_error":
                    if any(s.id == value for s in chain.servos):  # an id write may have renamed it
                        chain.inject_hardware_error(value)
                else:
                    frames, mangled = feeder.feed(value)
                    typed |= mangled | check_replies(frames)
            return "typed" if typed else "accepted"
        finally:
            chain.close()


