"""A fake RX200 behind a fake serial port, at the Dynamixel protocol 2.0 byte level.

The real dynamixel_sdk (packets, CRC, byte stuffing, sync read/write) and LeRobot's DynamixelMotorsBus run
unchanged against it; only ``PortHandler``'s serial port is replaced. The fake models what matters on the real arm:
control tables (EEPROM writes refused while torque is on), Secondary_ID (a servo also obeys writes to its
secondary id, silently), Drive_Mode reverse and Homing_Offset, Min/Max_Position_Limit (out-of-range goals ignored),
time-based profiles in virtual time, torque on = go to Goal_Position, PWM mode for the gripper, mechanical
assembly offsets, hardware errors (torque off, alert bit in every status), missing servos, and two servos on one
joint that fight (overload) if their goals disagree.
"""

from __future__ import annotations

import math

import dynamixel_sdk as dxl
import numpy as np
from lerobot.motors.dynamixel.tables import X_SERIES_CONTROL_TABLE as TABLE

from rx200_learn.robot.timing import Segment

R = 2 * math.pi / 4096
CRC = dxl.Protocol2PacketHandler().updateCRC
EEPROM_END = 64
MODEL_NUMBERS = {"xl430-w250": 1060, "xm430-w350": 1020}
FIGHT_TICKS = 40
ALERT = 0x80
ERR_INSTRUCTION, ERR_DATA_RANGE, ERR_ACCESS = 0x02, 0x04, 0x07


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
        self.mem = bytearray(147)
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
        return v - (1 << (8 * n)) if name in ("Homing_Offset", "Goal_PWM", "Present_PWM") and v >> (8 * n - 1) else v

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
        self.rx = bytearray()
        self.addressed: list[tuple[int, int, int]] = []
        for s in self.servos.values():
            s.set("Goal_Position", s.present_from_joint(self.q[s.joint]))

    # ------------------------------------------------------------------------------------------ physics
    def joint_servos(self, joint: str) -> list[FakeServo]:
        return [s for s in self.servos.values() if s.joint == joint]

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

    def move_by_hand(self, joint: str, q: float) -> None:
        """Someone moves a joint with torque off (the leader arm, teach mode, calibration poses)."""
        self.update()
        if any(s.get("Torque_Enable") for s in self.joint_servos(joint)):
            raise AssertionError(f"{joint} has torque on: it cannot be moved by hand")
        self.q[joint] = float(q)
        self.segments.pop(joint, None)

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
        body = bytes([id_]) + (len(params) + 4).to_bytes(2, "little") + bytes([0x55, error]) + params
        pkt = bytearray(b"\xff\xff\xfd\x00") + body
        stuffed = bytearray(pkt[:8])
        for b in pkt[8:]:
            stuffed.append(b)
            if stuffed[-3:] == b"\xff\xff\xfd":
                stuffed.append(0xFD)
        n = len(stuffed) - 7 + 2
        stuffed[5:7] = n.to_bytes(2, "little")
        crc = CRC(0, stuffed, len(stuffed))
        self.rx += stuffed + crc.to_bytes(2, "little")

    def _targets(self, id_: int, write: bool) -> list[FakeServo]:
        direct = [s for s in self.servos.values() if s.id == id_ and s.id not in self.missing]
        if not write:
            return direct
        return direct + [s for s in self.servos.values()
                         if s.get("Secondary_ID") == id_ and s.id != id_ and s.id not in self.missing]

    def handle(self, packet: bytes) -> None:
        pkt = bytes(packet)
        assert pkt[:4] == b"\xff\xff\xfd\x00", pkt
        n = int.from_bytes(pkt[5:7], "little")
        assert CRC(0, pkt, 7 + n - 2) == int.from_bytes(pkt[7 + n - 2:7 + n], "little"), "bad CRC"
        raw = pkt[8:7 + n - 2]
        params = bytearray()
        i = 0
        while i < len(raw):  # remove byte stuffing FF FF FD FD -> FF FF FD
            params.append(raw[i])
            if len(params) >= 3 and params[-3:] == b"\xff\xff\xfd" and i + 1 < len(raw) and raw[i + 1] == 0xFD:
                i += 1
            i += 1
        id_, inst = pkt[4], pkt[7]
        if inst in (dxl.INST_WRITE, dxl.INST_SYNC_WRITE):  # (instruction, addressed id, address)
            addr = int.from_bytes(params[0:2], "little")
            ids = [id_] if inst == dxl.INST_WRITE else list(params[4::int.from_bytes(params[2:4], "little") + 1])
            self.addressed += [(inst, i_, addr) for i_ in ids]
        self.update()
        if inst == dxl.INST_PING:
            ids = [s.id for s in self.servos.values() if s.id not in self.missing] if id_ == 0xFE else \
                [s.id for s in self._targets(id_, False)]
            for i_ in ids:
                self._status(i_, 0, self.servos[i_].mem[0:2] + bytes([self.servos[i_].get("Firmware_Version")]))
        elif inst == dxl.INST_READ:
            addr, ln = int.from_bytes(params[0:2], "little"), int.from_bytes(params[2:4], "little")
            for s in self._targets(id_, False):
                self._status(s.id, 0, bytes(s.mem[addr:addr + ln]))
        elif inst == dxl.INST_WRITE:
            addr, data = int.from_bytes(params[0:2], "little"), bytes(params[2:])
            for s in self._targets(id_, True):
                err = self._write(s, addr, data)
                if s.id == id_ and id_ != 0xFE:
                    self._status(s.id, err)
            self._check_fights()
        elif inst == dxl.INST_SYNC_READ:
            addr, ln = int.from_bytes(params[0:2], "little"), int.from_bytes(params[2:4], "little")
            for i_ in params[4:]:
                for s in self._targets(i_, False):
                    self._status(s.id, 0, bytes(s.mem[addr:addr + ln]))
        elif inst == dxl.INST_SYNC_WRITE:
            addr, ln = int.from_bytes(params[0:2], "little"), int.from_bytes(params[2:4], "little")
            body = params[4:]
            for k in range(0, len(body), ln + 1):
                for s in self._targets(body[k], True):
                    self._write(s, addr, bytes(body[k + 1:k + 1 + ln]))
            self._check_fights()
        elif id_ != 0xFE:
            for s in self._targets(id_, False):
                self._status(s.id, ERR_INSTRUCTION)


class FakePortHandler(dxl.PortHandler):
    """dynamixel_sdk's PortHandler with the serial port replaced by a FakeRX200."""

    arm: FakeRX200 | None = None  # set by install()

    def setupPort(self, cflag_baud):  # noqa: N802 - SDK name
        if self.arm is None:
            raise OSError(f"no fake arm on {self.port_name}")
        self.is_open = True
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True

    def closePort(self):  # noqa: N802
        self.is_open = False

    def clearPort(self):  # noqa: N802
        pass

    def writePort(self, packet):  # noqa: N802
        self.arm.handle(bytes(packet))
        return len(packet)

    def readPort(self, length):  # noqa: N802
        out = bytes(self.arm.rx[:length])
        del self.arm.rx[:length]
        return out

    def getBytesAvailable(self):  # noqa: N802
        return len(self.arm.rx)

    def isPacketTimeout(self):  # noqa: N802 - replies are immediate: nothing pending means nothing will come
        return not self.arm.rx


def install(monkeypatch, arms: dict[str, FakeRX200]) -> None:
    """Route DynamixelMotorsBus(port) to the fake arm registered under that port name."""

    def factory(port_name):
        handler = FakePortHandler(port_name)
        handler.arm = arms.get(port_name)
        return handler

    monkeypatch.setattr(dxl, "PortHandler", factory)
