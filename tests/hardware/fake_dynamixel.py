"""A fake RX200 behind a pseudo-terminal, at the Dynamixel protocol 2.0 byte level.

LeRobot's SerialMotorsBus and rustypot (packets, CRC, byte stuffing, sync read/write, timeouts) run unchanged against
it: rustypot opens the slave side of a pty as it would open the U2D2's /dev/ttyUSB0, and a thread on the master side
splits the byte stream into instruction packets, hands each to ``FakeRX200.handle`` and writes its status packets
back. The fake models what matters on the real arm: control tables (EEPROM writes refused while torque is on),
Secondary_ID (a servo also obeys writes to its secondary id, silently), Drive_Mode reverse and Homing_Offset,
Min/Max_Position_Limit (out-of-range goals ignored), time-based profiles in virtual time, torque on = go to
Goal_Position, PWM mode for the gripper, mechanical assembly offsets, hardware errors (torque off, alert bit in every
status), missing servos (no answer: rustypot waits for its timeout), and two servos on one joint that fight
(overload) if their goals disagree.

Every call on the rustypot bus ends with a fence (a marker packet written behind the bus's own bytes): when a bus
call returns, the fake has handled all it was sent, sync writes (which get no answer) included, as a servo does
within microseconds. So the test thread sees the arm as the bus left it and virtual time never moves between a
write and its effect.
"""

from __future__ import annotations

import fcntl
import functools
import math
import os
import select
import struct
import tempfile
import termios
import threading
import time
import tty

import numpy as np
import rustypot

from rx200_learn.kinematics.timing import Segment

R = 2 * math.pi / 4096
EEPROM_END = 64
MODEL_NUMBERS = {"xl430-w250": 1060, "xm430-w350": 1020}
FIGHT_TICKS = 40
ALERT = 0x80
ERR_INSTRUCTION, ERR_DATA_RANGE, ERR_ACCESS = 0x02, 0x04, 0x07
HEADER = b"\xff\xff\xfd\x00"
BROADCAST = 0xFE
INST_PING, INST_READ, INST_WRITE, INST_STATUS = 0x01, 0x02, 0x03, 0x55
INST_SYNC_READ, INST_SYNC_WRITE, INST_FAST_SYNC_READ, INST_BULK_READ = 0x82, 0x83, 0x8A, 0x92
# rustypot 1.13 sends READ (Model_Number for the handshake, no PING), WRITE, SYNC_READ and SYNC_WRITE; any other
# instruction (FAST_SYNC_READ, BULK_READ ...) gets an instruction error, as from a servo without it
FENCE_ID, INST_FENCE = 0xFC, 0x7F  # the fake's own marker (no servo has id 0xFC, no instruction is 0x7F)
PORT = os.path.join(tempfile.gettempdir(), f"rx200-fake-{os.getpid()}", "ttyDXL")  # a symlink to the pty's slave


def _crc_table() -> list[int]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return table


CRC_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """Dynamixel protocol 2.0 CRC-16 (polynomial 0x8005, initial value 0), as in the Robotis e-manual."""
    crc = 0
    for b in data:
        crc = ((crc << 8) ^ CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def _camel(name: str) -> str:
    return "_".join(w.upper() if w in ("id", "pwm", "led") else w.capitalize() for w in name.split("_"))


# The X-series control table (XL430 / XM430 share its addresses), as rustypot defines it: "Goal_Position" -> (116, 4)
_REGISTERS = rustypot.find_model("xm430-w350")[1].registers()
TABLE = {_camel(r.name): (r.addr, r.size) for r in _REGISTERS}
SIGNED = {_camel(r.name) for r in _REGISTERS if r.encoding == "twos_complement"}


def _locked(method):
    """Run under the arm's lock: the pty thread (handle) and the test thread (inject_error, move_by_hand ...)."""

    @functools.wraps(method)
    def locked(self, *args, **kwargs):
        with self.lock:
            return method(self, *args, **kwargs)

    return locked


class Replan:
    """A goal that arrives while moving: a cubic from the present position and velocity to the goal at rest in T
    (the servo re-plans from its current velocity, it does not stop first)."""

    def __init__(self, q0: float, v0: float, q1: float, duration: float):
        self.q0, self.v0, self.q1, self.duration = q0, v0, q1, max(duration, 1e-3)

    def position(self, t):
        T = self.duration
        t = min(max(float(t), 0.0), T)
        d = self.q1 - self.q0
        c2 = (3 * d - 2 * self.v0 * T) / T**2
        c3 = (self.v0 * T - 2 * d) / T**3
        return self.q0 + self.v0 * t + c2 * t**2 + c3 * t**3

    def velocity(self, t):
        h = 1e-4
        return (self.position(t + h) - self.position(t - h)) / (2 * h) if 0 < t < self.duration else 0.0


class VirtualClock:
    """Time (s) that moves only when someone sleeps."""

    def __init__(self):
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += max(0.0, float(dt))


class FakeServo:
    def __init__(self, id_: int, model: str, joint: str, mount_sign: int, assembly_ticks: int):
        self.id, self.joint, self.mount_sign, self.assembly = id_, joint, mount_sign, assembly_ticks
        self.mem = bytearray(256)
        defaults = {"Model_Number": MODEL_NUMBERS[model], "Firmware_Version": 46, "ID": id_, "Baud_Rate": 3,
                    "Return_Delay_Time": 250, "Drive_Mode": 0, "Operating_Mode": 3, "Secondary_ID": 255,
                    "Protocol_Type": 2, "Min_Position_Limit": 0, "Max_Position_Limit": 4095, "PWM_Limit": 885,
                    "Velocity_Limit": 265, "Shutdown": 52, "Status_Return_Level": 2}
        for k, v in defaults.items():
            self.set(k, v)
        self.goal_joint: float | None = None  # last accepted goal in joint units

    def get(self, name: str) -> int:
        addr, n = TABLE[name]
        v = int.from_bytes(self.mem[addr:addr + n], "little")
        return v - (1 << (8 * n)) if name in SIGNED and v >> (8 * n - 1) else v

    def set(self, name: str, value: int) -> None:
        addr, n = TABLE[name]
        self.mem[addr:addr + n] = (int(value) % (1 << (8 * n))).to_bytes(n, "little")

    @property
    def reverse(self) -> bool:
        return bool(self.get("Drive_Mode") & 1)

    def present_from_joint(self, q: float) -> int:
        horn = 2048 + self.mount_sign * q / R + self.assembly
        raw = 4096 - horn if self.reverse else horn
        return int(round(raw + self.get("Homing_Offset")))

    def joint_from_present(self, present: int) -> float:
        raw = present - self.get("Homing_Offset")
        horn = 4096 - raw if self.reverse else raw
        return (horn - 2048 - self.assembly) * R / self.mount_sign


class FakeRX200:
    """Seven servos on one bus, carried by a simulated arm. Joint units: rad (gripper: horn angle, rad)."""

    def __init__(self, clock: VirtualClock, q0=(0.0, -1.80, 1.55, 0.8, 0.0), gripper_horn: float = 1.0,
                 assembly=(12, -25, -45, 18, -9, 7, -14), wrist_angle_model: str = "xl430-w250"):
        self.clock = clock
        self.lock = threading.RLock()
        rows = [(1, "xl430-w250", "waist", 1), (2, "xm430-w350", "shoulder", 1), (3, "xm430-w350", "shoulder", -1),
                (4, "xm430-w350", "elbow", -1), (5, wrist_angle_model, "wrist_angle", -1),
                (6, "xl430-w250", "wrist_rotate", 1), (7, "xl430-w250", "gripper", 1)]
        self.servos = {i: FakeServo(i, m, j, s, a) for (i, m, j, s), a in zip(rows, assembly, strict=True)}
        self.q = dict(zip(("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate"), map(float, q0), strict=True))
        self.q["gripper"] = float(gripper_horn)
        self.segments: dict[str, tuple[Segment, float]] = {}
        self.gripper_limits = (-0.378, 1.271)  # horn angles of 15 and 37 mm fingers
        self.object_horn: float | None = None  # an object between the fingers stops them here
        self._last_t = clock.now()
        self.missing: set[int] = set()
        self.log: list[tuple] = []  # (time, id, register, value) of accepted goal / torque writes
        self.rejected: list[tuple] = []
        self.rx = bytearray()  # status packets not yet sent back
        self.addressed: list[tuple[int, int, int]] = []
        for s in self.servos.values():
            s.set("Goal_Position", s.present_from_joint(self.q[s.joint]))

    # ------------------------------------------------------------------------------------------ physics
    def joint_servos(self, joint: str) -> list[FakeServo]:
        return [s for s in self.servos.values() if s.joint == joint]

    @_locked
    def update(self) -> None:
        t = self.clock.now()
        dt, self._last_t = t - self._last_t, t
        for joint, (seg, t0) in list(self.segments.items()):
            self.q[joint] = float(seg.position(t - t0))
        g = self.servos[7]
        if g.get("Torque_Enable") and g.get("Operating_Mode") == 16 and dt > 0:
            rate = g.get("Goal_PWM") / 885 * 6.0  # rad/s, XL430 no-load ~57 rpm
            lo, hi = self.gripper_limits
            if self.object_horn is not None:
                lo = max(lo, self.object_horn)
            self.q["gripper"] = float(np.clip(self.q["gripper"] + rate * dt, lo, hi))
        for s in self.servos.values():
            s.set("Present_Position", s.present_from_joint(self.q[s.joint]))
            seg = self.segments.get(s.joint)
            s.set("Moving", int(seg is not None and t - seg[1] < seg[0].duration))

    @_locked
    def move_by_hand(self, joint: str, q: float) -> None:
        """Someone moves a joint with torque off (the leader arm, teach mode, calibration poses)."""
        self.update()
        if any(s.get("Torque_Enable") for s in self.joint_servos(joint)):
            raise AssertionError(f"{joint} has torque on: it cannot be moved by hand")
        self.q[joint] = float(q)
        self.segments.pop(joint, None)

    @_locked
    def inject_error(self, id_: int, bits: int = 1 << 5) -> None:
        """A servo trips (default: overload): error bits set, torque off, the joint stops where it is."""
        self.update()
        s = self.servos[id_]
        s.set("Hardware_Error_Status", bits)
        s.set("Torque_Enable", 0)
        self._freeze(s.joint)

    def _freeze(self, joint: str) -> None:
        if not any(x.get("Torque_Enable") for x in self.joint_servos(joint)):
            self.segments.pop(joint, None)

    def _start_move(self, s: FakeServo) -> None:
        """The servo's Goal_Position becomes the joint's target (time-based profile from Drive_Mode bit 2)."""
        goal = s.get("Goal_Position")
        if s.get("Operating_Mode") != 3 or not s.get("Torque_Enable"):
            return
        s.goal_joint = s.joint_from_present(goal)
        T = s.get("Profile_Velocity") / 1000.0 if s.get("Drive_Mode") & 4 else 0.0
        ta = s.get("Profile_Acceleration") / 1000.0 if s.get("Drive_Mode") & 4 else 0.0
        q0, now = self.q[s.joint], self.clock.now()
        running = self.segments.get(s.joint)
        v0 = 0.0
        if running is not None:
            seg, t0 = running
            h = 1e-3
            v0 = float((seg.position(now - t0 + h) - seg.position(now - t0 - h)) / (2 * h)) \
                if 0 < now - t0 < seg.duration else 0.0
        if abs(v0) > 1e-6 and T > 0:
            self.segments[s.joint] = (Replan(q0, v0, s.goal_joint, T), now)
        else:
            self.segments[s.joint] = (Segment(np.array(q0), np.array(s.goal_joint), T, ta), now)

    def _check_fights(self) -> None:
        """Two torqued servos on one joint with goals apart pull against each other until both overload."""
        for joint in ("shoulder",):
            on = [s for s in self.joint_servos(joint) if s.get("Torque_Enable") and s.goal_joint is not None]
            if len(on) == 2 and abs(on[0].goal_joint - on[1].goal_joint) > FIGHT_TICKS * R:
                for x in on:
                    x.set("Hardware_Error_Status", 1 << 5)
                    x.set("Torque_Enable", 0)
                self._freeze(joint)

    def _write(self, s: FakeServo, addr: int, data: bytes) -> int:
        """Apply a write to one servo; returns the status error byte."""
        if addr < EEPROM_END and s.get("Torque_Enable"):
            self.rejected.append((self.clock.now(), s.id, addr, bytes(data), "EEPROM while torque on"))
            return ERR_ACCESS
        goal_addr = TABLE["Goal_Position"][0]
        if addr == goal_addr and s.get("Operating_Mode") == 3:
            v = int.from_bytes(data, "little", signed=True)
            if not s.get("Min_Position_Limit") <= v <= s.get("Max_Position_Limit"):
                self.rejected.append((self.clock.now(), s.id, addr, v, "goal outside the position limits"))
                return ERR_DATA_RANGE
        if addr == TABLE["Torque_Enable"][0] and data[0] and s.get("Hardware_Error_Status"):
            return ERR_ACCESS  # needs a reboot
        s.mem[addr:addr + len(data)] = data
        if addr == goal_addr:
            self.log.append((self.clock.now(), s.id, "Goal_Position", s.get("Goal_Position")))
            self._start_move(s)
        elif addr == TABLE["Torque_Enable"][0]:
            self.log.append((self.clock.now(), s.id, "Torque_Enable", data[0]))
            if data[0]:
                self._start_move(s)  # a servo that gets torque drives to its Goal_Position
            else:
                self._freeze(s.joint)
        return 0

    # ----------------------------------------------------------------------------------------- protocol
    def _status(self, id_: int, error: int, params: bytes = b"") -> None:
        if self.servos[id_].get("Hardware_Error_Status"):
            error |= ALERT
        body = bytes([id_]) + (len(params) + 4).to_bytes(2, "little") + bytes([INST_STATUS, error]) + params
        pkt = bytearray(b"\xff\xff\xfd\x00") + body
        stuffed = bytearray(pkt[:8])
        for b in pkt[8:]:
            stuffed.append(b)
            if stuffed[-3:] == b"\xff\xff\xfd":
                stuffed.append(0xFD)
        n = len(stuffed) - 7 + 2
        stuffed[5:7] = n.to_bytes(2, "little")
        crc = crc16(stuffed)
        self.rx += stuffed + crc.to_bytes(2, "little")

    def _targets(self, id_: int, write: bool) -> list[FakeServo]:
        direct = [s for s in self.servos.values() if s.id == id_ and s.id not in self.missing]
        if not write:
            return direct
        return direct + [s for s in self.servos.values()
                         if s.get("Secondary_ID") == id_ and s.id != id_ and s.id not in self.missing]

    @_locked
    def handle(self, packet: bytes) -> None:
        pkt = bytes(packet)
        assert pkt[:4] == b"\xff\xff\xfd\x00", pkt
        n = int.from_bytes(pkt[5:7], "little")
        assert crc16(pkt[:7 + n - 2]) == int.from_bytes(pkt[7 + n - 2:7 + n], "little"), f"bad CRC: {pkt.hex()}"
        raw = pkt[8:7 + n - 2]
        params = bytearray()
        i = 0
        while i < len(raw):  # remove byte stuffing FF FF FD FD -> FF FF FD
            params.append(raw[i])
            if len(params) >= 3 and params[-3:] == b"\xff\xff\xfd" and i + 1 < len(raw) and raw[i + 1] == 0xFD:
                i += 1
            i += 1
        id_, inst = pkt[4], pkt[7]
        if inst in (INST_WRITE, INST_SYNC_WRITE):  # (instruction, addressed id, address)
            addr = int.from_bytes(params[0:2], "little")
            ids = [id_] if inst == INST_WRITE else list(params[4::int.from_bytes(params[2:4], "little") + 1])
            self.addressed += [(inst, i_, addr) for i_ in ids]
        self.update()
        if inst == INST_PING:
            ids = [s.id for s in self.servos.values() if s.id not in self.missing] if id_ == BROADCAST else \
                [s.id for s in self._targets(id_, False)]
            for i_ in ids:
                self._status(i_, 0, self.servos[i_].mem[0:2] + bytes([self.servos[i_].get("Firmware_Version")]))
        elif inst == INST_READ:
            addr, ln = int.from_bytes(params[0:2], "little"), int.from_bytes(params[2:4], "little")
            for s in self._targets(id_, False):
                self._status(s.id, 0, bytes(s.mem[addr:addr + ln]))
        elif inst == INST_WRITE:
            addr, data = int.from_bytes(params[0:2], "little"), bytes(params[2:])
            for s in self._targets(id_, True):
                err = self._write(s, addr, data)
                if s.id == id_ and id_ != BROADCAST:
                    self._status(s.id, err)
            self._check_fights()
        elif inst == INST_SYNC_READ:
            addr, ln = int.from_bytes(params[0:2], "little"), int.from_bytes(params[2:4], "little")
            for i_ in params[4:]:
                for s in self._targets(i_, False):
                    self._status(s.id, 0, bytes(s.mem[addr:addr + ln]))
        elif inst == INST_SYNC_WRITE:
            addr, ln = int.from_bytes(params[0:2], "little"), int.from_bytes(params[2:4], "little")
            body = params[4:]
            for k in range(0, len(body), ln + 1):
                for s in self._targets(body[k], True):
                    self._write(s, addr, bytes(body[k + 1:k + 1 + ln]))
            self._check_fights()
        elif id_ != BROADCAST:
            for s in self._targets(id_, False):
                self._status(s.id, ERR_INSTRUCTION)


def packet(id_: int, inst: int, params: bytes = b"") -> bytes:
    """An instruction packet (no byte stuffing: for the fake's own markers and tests' hand-made packets)."""
    body = HEADER + bytes([id_]) + (len(params) + 3).to_bytes(2, "little") + bytes([inst]) + params
    return body + crc16(body).to_bytes(2, "little")


FENCE = packet(FENCE_ID, INST_FENCE)


class PtyPort:
    """A pty whose slave ``path`` (and ``link``, a symlink to it, when given) is the arm's serial port. A daemon
    thread serves the master: instruction packets in, ``arm.handle``, status packets (``arm.rx``) out."""

    def __init__(self, arm: FakeRX200, link: str | None = None, fence_timeout: float = 10.0):
        self.arm, self.link, self.fence_timeout = arm, link, fence_timeout
        self.master, self.slave = os.openpty()
        for fd in (self.master, self.slave):  # raw both ways, no echo: the fake must not read its own replies back
            tty.setraw(fd)
        lflag = termios.tcgetattr(self.slave)[3]
        assert not lflag & (termios.ECHO | termios.ICANON), "pty slave not raw"
        self.path = os.ttyname(self.slave)  # the slave stays open here: bus reconnects find the pty alive
        arm.pty = self
        if link:
            os.makedirs(os.path.dirname(link), exist_ok=True)
            if os.path.lexists(link):
                os.unlink(link)
            os.symlink(self.path, link)
        self.instructions: list[tuple[int, int]] = []  # (id, instruction) of every packet the bus sent
        self.errors: list[BaseException] = []  # what handle raised (bad CRC ...): the next fence raises it
        self.closed = False
        self._cond = threading.Condition()
        self._fences_sent = self._fences_seen = 0
        self._stop_r, self._stop_w = os.pipe()
        self._thread = threading.Thread(target=self._serve, name=f"fake RX200 on {link or self.path}", daemon=True)
        self._thread.start()

    def serves(self, port: str) -> bool:
        return not self.closed and os.path.realpath(port) == self.path

    # ------------------------------------------------------------------------------------------ the thread
    def _serve(self) -> None:
        buf = bytearray()
        while True:
            ready, _, _ = select.select([self.master, self._stop_r], [], [])
            if self._stop_r in ready:
                return
            try:
                chunk = os.read(self.master, 4096)
            except OSError:
                return
            buf += chunk
            while (pkt := self._next_packet(buf)) is not None:
                self._dispatch(pkt)

    @staticmethod
    def _next_packet(buf: bytearray) -> bytes | None:
        """Take the next whole packet off ``buf`` (bytes before a header are line noise, dropped)."""
        start = buf.find(HEADER)
        if start < 0:
            del buf[:max(0, len(buf) - len(HEADER) + 1)]  # keep what may be the start of a header
            return None
        del buf[:start]
        if len(buf) < 7:
            return None
        end = 7 + int.from_bytes(buf[5:7], "little")
        if len(buf) < end:
            return None
        pkt = bytes(buf[:end])
        del buf[:end]
        return pkt

    def _dispatch(self, pkt: bytes) -> None:
        if pkt[4] == FENCE_ID and pkt[7] == INST_FENCE:
            with self._cond:
                self._fences_seen += 1
                self._cond.notify_all()
            return
        self.instructions.append((pkt[4], pkt[7]))
        try:
            with self.arm.lock:
                self.arm.handle(pkt)
                out = bytes(self.arm.rx)
                self.arm.rx.clear()
        except BaseException as e:  # noqa: BLE001 - reported to the test thread by the next fence
            self.errors.append(e)
            return
        while out:
            try:
                out = out[os.write(self.master, out):]
            except OSError:
                return

    # ------------------------------------------------------------------------------------ the test thread
    def fence(self) -> None:
        """Return once the thread has handled every byte written to the port before this call (a marker goes
        down the same pty behind them); raise what handle raised meanwhile."""
        if self.closed:
            return
        with self._cond:
            self._fences_sent += 1
            mine = self._fences_sent
            os.write(self.slave, FENCE)
            if not self._cond.wait_for(lambda: self._fences_seen >= mine, self.fence_timeout):
                raise AssertionError(f"the fake RX200 on {self.path} did not get through its input in "
                                     f"{self.fence_timeout} s")
        if self.errors:
            raise AssertionError(f"the fake RX200 failed on a packet: {self.errors[0]!r}") from self.errors.pop(0)

    def pending(self) -> int:
        """Bytes waiting in the port's input queue for the bus to read."""
        return struct.unpack("i", fcntl.ioctl(self.slave, termios.FIONREAD, b"\0" * 4))[0]

    def send_unasked(self, data: bytes, timeout: float = 5.0) -> None:
        """Bytes nobody asked for on the line (a status packet after its timeout, or part of one); returns once
        they wait in the port's input queue."""
        before = self.pending()
        os.write(self.master, data)
        deadline = time.monotonic() + timeout
        while self.pending() < before + len(data):
            if time.monotonic() > deadline:
                raise AssertionError(f"{len(data)} bytes written to the pty did not reach its input queue")
            time.sleep(0.001)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        os.write(self._stop_w, b"x")
        self._thread.join(timeout=5)
        for fd in (self.master, self.slave, self._stop_r, self._stop_w):
            os.close(fd)
        if self.link and os.path.islink(self.link) and os.readlink(self.link) == self.path:
            os.unlink(self.link)
            try:
                os.rmdir(os.path.dirname(self.link))
            except OSError:
                pass


class FencedBus:
    """rustypot.Bus on a fake arm's pty: every call ends with the port's fence (see the module docstring)."""

    def __init__(self, bus, port: PtyPort):
        self._bus, self._port = bus, port

    def __getattr__(self, name):
        attr = getattr(self._bus, name)
        if not callable(attr):
            return attr

        @functools.wraps(attr)
        def call(*args, **kwargs):
            try:
                return attr(*args, **kwargs)
            finally:
                self._port.fence()

        return call

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


REAL_BUS = rustypot.Bus
LIVE: list[PtyPort] = []  # open fake ports; close_all() at each test's teardown (conftest)


def _bus(serial_port, *args, **kwargs):
    bus = REAL_BUS(serial_port, *args, **kwargs)
    port = next((p for p in LIVE if p.serves(serial_port)), None)
    return FencedBus(bus, port) if port else bus


def install(monkeypatch, arms: dict[str, FakeRX200]) -> dict[str, PtyPort]:
    """Put each arm behind a pty reachable at its key (a symlink to the pty's slave, e.g. ``PORT``); rustypot's
    Bus then opens that real serial device. Returns {port name: PtyPort}; close_all() closes them."""
    ports = {}
    for name, arm in arms.items():
        ports[name] = PtyPort(arm, link=name)
        LIVE.append(ports[name])
    monkeypatch.setattr(rustypot, "Bus", _bus)
    return ports


def close_all() -> None:
    while LIVE:
        LIVE.pop().close()
