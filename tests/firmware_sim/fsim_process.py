"""Run the real ``firmware-sim`` CLI as a subprocess and talk to it with pymavlink over loopback UDP."""

from __future__ import annotations

import math
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil

import protocols.mavlink_dialect  # noqa: F401  (sets MAVLINK20=1 before pymavlink is imported)
from protocols.setpoint import encode_attitude_target

CLI = str(Path(sys.executable).with_name("firmware-sim"))


class Sim:
    """A running emulator process; ``--insecure`` unless ``--key-file`` is given (the protocol tests talk
    unsigned on purpose; by default a hand-started emulator generates a key and refuses them)."""

    def __init__(self, *args: str, timeout_s: float = 10.0) -> None:
        insecure = () if "--key-file" in args or "--insecure" in args else ("--insecure",)
        self.proc = subprocess.Popen(
            [CLI, *args, *insecure], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout_s)
        if not ready:
            self.proc.kill()
            raise RuntimeError("firmware-sim did not print READY")
        self.ready_line = self.proc.stdout.readline().rstrip("\n")
        if not self.ready_line.startswith("READY udp 127.0.0.1:"):
            err = self.proc.stderr.read()
            raise RuntimeError(f"unexpected first line {self.ready_line!r}: {err}")
        self.port = int(self.ready_line.rsplit(":", 1)[1])

    def signal(self, sig: int) -> None:
        self.proc.send_signal(sig)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                return self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
                return -9
        return self.proc.returncode


class Client:
    """A minimal ground station: udpout to the vehicle, reads one datagram at a time."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=255, source_component=190, dialect="common"
        )
        self.mav = self.conn.mav

    def hello(self, timeout_s: float = 5.0):
        """Send our HEARTBEAT until the vehicle's arrives."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            m = self.wait("HEARTBEAT", 0.5)
            if m is not None:
                return m
        raise AssertionError("no HEARTBEAT from the vehicle")

    def recv(self, timeout_s: float = 1.0):
        deadline = time.monotonic() + timeout_s
        while True:
            m = self.conn.recv_msg()
            if m is not None:
                return m
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            select.select([self.conn.port], [], [], min(left, 0.05))

    def wait(self, mtype: str | tuple, timeout_s: float = 2.0):
        types = (mtype,) if isinstance(mtype, str) else mtype
        deadline = time.monotonic() + timeout_s
        while True:
            m = self.recv(max(0.0, deadline - time.monotonic()))
            if m is None:
                return None
            if m.get_type() in types:
                return m

    def drain(self, seconds: float) -> list:
        out = []
        deadline = time.monotonic() + seconds
        while True:
            m = self.recv(max(0.0, deadline - time.monotonic()))
            if m is None:
                return out
            out.append(m)

    def setpoint(self, roll_rad=0.0, pitch_rad=0.0, yaw_rate_rad_s=0.0, thrust16=0, t_ms=0):
        f = encode_attitude_target(roll_rad, pitch_rad, 0.0, yaw_rate_rad_s, thrust16)
        self.mav.set_attitude_target_send(
            t_ms, 1, 1, f.type_mask, f.q_wxyz_ned, 0, 0, f.body_yaw_rate_rad_s, f.thrust01
        )

    def step(self, *args, **kw) -> dict:
        """Lockstep: send a setpoint, return the three per-step messages by type."""
        self.setpoint(*args, **kw)
        got = {}
        while len(got) < 3:
            m = self.wait(("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED"), 2.0)
            assert m is not None, "no telemetry after a lockstep setpoint"
            got[m.get_type()] = m
        return got

    def command(self, cmd: int, *params: float):
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(1, 1, cmd, 0, *p)
        return self.wait("COMMAND_ACK", 2.0)

    def close(self) -> None:
        self.conn.close()


def deg(x: float) -> float:
    return math.radians(x)
