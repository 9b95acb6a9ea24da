"""What one control cycle (read all joints + command the two active ones) costs, per backend.

A script, not a test:  .venv/bin/python benchmarks/bench_bus_cycle.py [--cycles N]

One cycle is the backend Arm's own `read()` then `command(set-point)`, called on the arm
inside the safety layer (`robot.arm.arm`) so the safety ramp is not part of the number. The
set-point moves every cycle (the measured start pose +- SWING_DEG on both active joints, in
turn), so every backend really sends it: the CiA 402 arm does not re-send an unchanged
set-point, and a cycle that repeats one would put no frame on the bus. On the emulated
backends the simulation only steps when the clock sleeps, and a bare read + command never
sleeps: what is measured is the protocol path (encode, emulated device, decode), not
physics. Beside each backend is the time the real bus needs on the wire for the same frames,
and the ratio measured / wire. All numbers come from one process; no time is asserted.

The `can-emu, acknowledged` row is the blocking form of the CiA 402 handshake on the same
backend: `Cia402Client.read()` then `Cia402Client.command()` per active joint, each returning
only once its drive has acknowledged (what activation's hold set-points and `move_to` do), so
it times how fast the client's set-point wait sees the reply. Before each timed cycle, untimed,
it waits until the drives' answers to the last handshake's end are in; otherwise the client
would take the previous acknowledge, still in the cached statusword, for the new one.

Wire-time assumptions (no turnaround, return delay time, bus arbitration or host latency):
- Dynamixel Protocol 2.0, 10 bits per byte (start, 8 data, stop): one sync read of present
  position (4 bytes) for 6 ids plus 6 status packets, and one sync write of goal position for
  2 ids, all built with firmware_iface.dynamixel.protocol (so byte stuffing is counted).
- CiA 402 over CAN at 1 Mbit/s: the frames the can-emu cycle really put on the bus, counted
  on both ends of the virtual bus with their DLCs (per commanded joint: the RPDO with the
  new-set-point bit, the TPDO that acknowledges it, the RPDO that ends the handshake and the
  TPDO after it; reading positions costs no frame, the drives' TPDOs are cached), as
  standard 11-bit data frames of 47 + 8*DLC bits, given both without stuff bits and with the
  worst case floor((34 + 8*DLC - 1) / 4) stuff bits. A real bus also carries the drives'
  6 position TPDOs (DLC 6) per cycle, which the emulated one sends only when a position
  changes; the static figure for those 6 TPDOs + 2 RPDOs is printed as well.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import bench_result
import numpy as np
from bench_result import Row, add_json_option, write
from rich.console import Console
from rich.table import Table

from firmware_iface.cia402.statemachine import SW_SETPOINT_ACK
from firmware_iface.dynamixel import protocol
from firmware_iface.dynamixel.control_table import X_SERIES_TABLE
from hal.arm import Arm
from hal.registry import Robot, open_robot
from hal.safety import SafeArm
from pointing.setup.config import load, robot_spec

BACKENDS = ("sim", "serial-emu", "can-emu")
WARM_UP = 30  # cycles before timing: first calls pay for allocations and caches

DXL_IDS = (1, 2, 3, 4, 5, 6)
DXL_ACTIVE = DXL_IDS[:2]
DXL_BAUDS = (1_000_000, 4_000_000)
DXL_BITS_PER_BYTE = 10
CAN_BITRATE = 1_000_000
CAN_FRAMES = (("TPDO in", 6, 6), ("RPDO out", 2, 6))  # static model: (what, frames per cycle, DLC)
SWING_DEG = 0.5  # the set-point moves this far either side of the start pose (> 1 Dynamixel tick)
ACKNOWLEDGED = "can-emu, acknowledged"


@dataclass(frozen=True)
class Wire:
    label: str
    bits: int
    bitrate: int

    @property
    def us(self) -> float:
        return 1e6 * self.bits / self.bitrate


@dataclass(frozen=True)
class Result:
    backend: str
    cycle_us: float
    p90_us: float
    cycles: int
    wire: tuple[Wire, ...]
    frames: str = ""  # what was counted on the bus, when it was


def dynamixel_cycle_bytes(ticks: int = 2048) -> dict[str, int]:
    """Bytes on the line for one cycle, from the protocol's own packet builders."""
    present, goal = X_SERIES_TABLE["present_position"], X_SERIES_TABLE["goal_position"]
    instruction = protocol.sync_read(DXL_IDS, present.address, present.size)
    replies = [protocol.status(i, 0, present.encode(ticks)) for i in DXL_IDS]
    write = protocol.sync_write(goal.address, goal.size, {i: goal.encode(ticks) for i in DXL_ACTIVE})
    return {
        "sync read": len(instruction),
        "6 status": sum(len(r) for r in replies),
        "sync write": len(write),
    }


def dynamixel_wire() -> tuple[Wire, ...]:
    total = sum(dynamixel_cycle_bytes().values())
    return tuple(
        Wire(f"DXL 2.0 @ {baud // 1_000_000} Mbaud, {total} B", total * DXL_BITS_PER_BYTE, baud)
        for baud in DXL_BAUDS
    )


def can_frame_bits(dlc: int, worst_case_stuffing: bool) -> int:
    """Standard 11-bit data frame: 47 + 8*DLC bits (incl. 3-bit interframe space), plus the
    worst-case stuff bits over the 34 + 8*DLC stuffed bits (SOF .. CRC) when asked."""
    bits = 47 + 8 * dlc
    if worst_case_stuffing:
        bits += (34 + 8 * dlc - 1) // 4
    return bits


def can_wire() -> tuple[Wire, ...]:
    """The static model: 6 TPDOs in and 2 RPDOs out per cycle."""
    out = []
    for worst, what in ((False, "no stuffing"), (True, "worst-case stuffing")):
        bits = sum(frames * can_frame_bits(dlc, worst) for _, frames, dlc in CAN_FRAMES)
        out.append(Wire(f"model: 6 TPDO + 2 RPDO, {what}", bits, CAN_BITRATE))
    return tuple(out)


class FrameTally:
    """Counts the frames sent on a python-can bus, by DLC (wraps the bus's `send`)."""

    def __init__(self, bus: Any) -> None:
        self.by_dlc: Counter[int] = Counter()
        send = bus.send

        def counted(msg: Any, timeout: float | None = None) -> None:
            send(msg, timeout)
            self.by_dlc[len(msg.data)] += 1

        bus.send = counted

    def reset(self) -> None:
        self.by_dlc.clear()

    @property
    def frames(self) -> int:
        return sum(self.by_dlc.values())

    def bits(self, worst_case_stuffing: bool) -> int:
        return sum(n * can_frame_bits(dlc, worst_case_stuffing) for dlc, n in self.by_dlc.items())


def can_wire_measured(host: FrameTally, drives: FrameTally, cycles: int) -> tuple[tuple[Wire, ...], str]:
    """Wire time per cycle of the frames that really went on the bus, both directions."""
    out = []
    n = (host.frames + drives.frames) / cycles
    for worst, what in ((False, "no stuffing"), (True, "worst-case stuffing")):
        bits = (host.bits(worst) + drives.bits(worst)) / cycles
        out.append(Wire(f"CAN 1 Mbit/s, {n:.1f} frames counted, {what}", round(bits), CAN_BITRATE))
    def dlcs(tally: FrameTally) -> str:
        return "/".join(str(d) for d in sorted(tally.by_dlc))

    counted = (f"{host.frames / cycles:.2f} out (DLC {dlcs(host)}), "
               f"{drives.frames / cycles:.2f} in (DLC {dlcs(drives)}) per cycle, over {cycles} cycles")
    return tuple(out) + can_wire(), counted


def wire_for(backend: str) -> tuple[Wire, ...]:
    if backend == "serial-emu":
        return dynamixel_wire()
    if backend == "can-emu":
        return can_wire()
    return ()


def set_points(start: np.ndarray) -> list[np.ndarray]:
    """Two set-points either side of `start`, so consecutive cycles always differ."""
    swing = math.radians(SWING_DEG)
    return [start + swing, start - swing]


def backend_arm(robot: Robot) -> Arm:
    """The backend's own `Arm` under the safety layer (`SafeArm.arm`), which every registered
    backend puts its arm behind; anything else is refused by name."""
    if not isinstance(robot.arm, SafeArm):
        raise TypeError(f"expected the arm behind hal.safety.SafeArm, got {type(robot.arm).__name__}")
    return robot.arm.arm


Cycle = Callable[[int], None]  # one control cycle, given its number


@dataclass(frozen=True)
class Timed:
    """A cycle, and what must hold before it is timed (untimed, outside the cycle)."""

    cycle: Cycle
    settle: Callable[[], None] = lambda: None


def arm_cycle(robot: Robot) -> Timed:
    """The backend Arm's own read + command of a moving set-point (never waits on a reply)."""
    arm = backend_arm(robot)  # the cycle times the bus, not the safety layer's ramp
    targets = set_points(arm.read().positions)

    def cycle(k: int) -> None:
        arm.read()
        arm.command(targets[k % 2])

    return Timed(cycle)


def acknowledged_cycle(robot: Robot) -> Timed:
    """Read + the client's blocking `command` per active joint, which returns only once the
    drive has acknowledged: the set-point wait activation and `move_to` use."""
    cia402 = robot.lab_arm
    client, names = cia402.client, cia402.spec.joint_names
    nodes = [client.nodes[client.joints[name].node_id] for name in names]
    targets = set_points(backend_arm(robot).read().positions)

    def cycle(k: int) -> None:
        client.read()
        for name, rad in zip(names, targets[k % 2]):
            client.command(name, float(rad))

    def settle() -> None:
        # The client reads the acknowledge from the drive's latest TPDO: until the drive's
        # answer to the last handshake's end is in, a new set-point would be taken as
        # acknowledged at once and nothing would be waited for.
        deadline = time.monotonic() + 1.0
        while client.setpoint_handshakes or any(node.statusword & SW_SETPOINT_ACK for node in nodes):
            if time.monotonic() > deadline:
                raise RuntimeError("the drives kept their set-point acknowledge up for 1 s")
            client.poll_setpoints()  # ends activation's own handshakes, sent without waiting
            time.sleep(0)

    return Timed(cycle, settle)


# (row label, backend, the cycle on it)
CYCLES: tuple[tuple[str, str, Callable[[Robot], Timed]], ...] = (
    *((name, name, arm_cycle) for name in BACKENDS),
    (ACKNOWLEDGED, "can-emu", acknowledged_cycle),
)


def measure(label: str, backend: str, make: Callable[[Robot], Timed], cycles: int) -> Result:
    cfg = load(None, {"backend": backend})
    with open_robot(backend, robot_spec(cfg), cfg.backend_options) as robot:
        robot.arm.configure()
        robot.arm.activate()
        timed = make(robot)
        tallies = None
        if backend == "can-emu":
            bridge = robot.bridge
            tallies = FrameTally(bridge.host_bus.bus), FrameTally(bridge.drive_bus.bus)
        for k in range(WARM_UP):
            timed.settle()
            timed.cycle(k)
        for tally in tallies or ():
            tally.reset()
        times = []
        for k in range(WARM_UP, WARM_UP + cycles):
            timed.settle()
            t0 = time.perf_counter()
            timed.cycle(k)
            times.append(time.perf_counter() - t0)
    times.sort()
    wire, frames = wire_for(backend), ""
    if tallies is not None:
        wire, frames = can_wire_measured(*tallies, cycles)
    return Result(label, 1e6 * statistics.median(times), 1e6 * times[int(0.9 * (len(times) - 1))],
                  cycles, wire, frames)


def report(results: list[Result]) -> None:
    console = Console(width=140)
    cycles = results[0].cycles
    table = Table(title=f"one control cycle (inner Arm read + command of a moving set-point), wall us, "
                        f"median of {cycles}")
    for column in ("backend", "median us", "p90 us", "/ sim", "bus on the wire", "wire us",
                   "measured / wire"):
        table.add_column(column, justify="right")
    base = next(r for r in results if r.backend == "sim").cycle_us
    for r in results:
        first = (r.backend, f"{r.cycle_us:.1f}", f"{r.p90_us:.1f}", f"{r.cycle_us / base:.1f}")
        if not r.wire:
            table.add_row(*first, "-", "-", "-")
        for k, w in enumerate(r.wire):
            table.add_row(*(first if k == 0 else ("",) * 4),
                          w.label, f"{w.us:.1f}", f"{r.cycle_us / w.us:.2f}")
    console.print(table)

    dxl = dynamixel_cycle_bytes()
    parts = ", ".join(f"{k} {v} B" for k, v in dxl.items())
    console.print(f"Dynamixel bytes per cycle: {parts} = {sum(dxl.values())} B at "
                  f"{DXL_BITS_PER_BYTE} bits/byte (no return delay or turnaround counted)")
    frames = "; ".join(
        f"{what}: {n} x DLC {dlc} = {can_frame_bits(dlc, False)} bits/frame, "
        f"{can_frame_bits(dlc, True)} with worst-case stuffing" for what, n, dlc in CAN_FRAMES)
    console.print(f"CAN frames per cycle, static model: {frames}")
    for r in results:
        if r.frames:
            console.print(f"{r.backend} frames counted on the bus: {r.frames}")
    console.print("emulated backends: the simulation steps only when the clock sleeps, so these "
                  "cycles exercise the protocol path, not physics")
    console.print(f"numpy {np.__version__}")


def result(results: list[Result]) -> bench_result.Result:
    """Each emulated backend's cycle against its first wire figure: for CAN the frames counted,
    without stuffing (the strictest); for Dynamixel 1 Mbaud, the lab chain's rate."""
    rows = tuple(
        Row(f"one control cycle on {r.backend} vs its wire time ({r.wire[0].label}), median of {r.cycles}",
            f"wire {r.wire[0].us:.0f} us", f"cycle {r.cycle_us:.0f} us (p90 {r.p90_us:.0f})", r.cycle_us / r.wire[0].us)
        for r in results if r.wire)
    figures: dict[str, bench_result.Figure] = {}
    for r in results:
        figures |= {f"{r.backend} median us": r.cycle_us, f"{r.backend} p90 us": r.p90_us}
        figures |= {f"{r.backend} {w.label} us": w.us for w in r.wire}
    return bench_result.Result("bench_bus_cycle", rows, figures)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=300, help="timed cycles per backend")
    add_json_option(parser)
    args = parser.parse_args()
    results = [measure(label, backend, make, args.cycles) for label, backend, make in CYCLES]
    report(results)
    write(args.json, result(results))


if __name__ == "__main__":
    main()
