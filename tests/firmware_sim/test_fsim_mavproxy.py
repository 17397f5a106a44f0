"""MAVProxy (a real third-party ground station, headless, loopback only) sees the emulator as a vehicle."""

import socket
import subprocess
import time

from fsim_process import Sim

from tests.mavproxy_helpers import Lines, start_mavproxy


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_mavproxy_connects_watches_and_reads_and_sets_parameters(tmp_path):  # 28 = 24 gains + 4 noise levels
    port = free_udp_port()
    mp = start_mavproxy(f"udpin:127.0.0.1:{port}", tmp_path, tmp_path, "--cmd=watch HEARTBEAT ATTITUDE")
    sim = None
    try:
        out = Lines(mp.stdout)
        assert out.wait_for("Waiting for heartbeat", 30) is not None
        sim = Sim("--connect", f"udpout:127.0.0.1:{port}", "--mode", "realtime", "--sensing", "perfect")
        assert out.wait_for("Detected vehicle 1:1", 20) is not None
        assert out.wait_for("HEARTBEAT {type : 2", 10) is not None  # MAV_TYPE_QUADROTOR
        assert out.wait_for("< ATTITUDE {time_boot_ms", 10) is not None
        assert out.wait_for("Received 28 parameters", 30) is not None
        mp.stdin.write("param show RATE_RLL_KD\n")
        mp.stdin.flush()
        line = out.wait_for("RATE_RLL_KD", 10)
        assert line is not None
        assert float(line.split()[-1]) == 2.5
        mp.stdin.write("param set RATE_RLL_KP 210\n")
        mp.stdin.flush()
        time.sleep(1.0)
        mp.stdin.write("param fetch\n")  # re-read everything from the vehicle
        mp.stdin.flush()
        assert out.wait_for("Received 28 parameters", 30) is not None
        mp.stdin.write("param show RATE_RLL_KP\n")
        mp.stdin.flush()
        line = out.wait_for("RATE_RLL_KP", 10)
        assert line is not None
        assert float(line.split()[-1]) == 210.0
    finally:
        if sim is not None:
            assert sim.stop() == 0
        mp.terminate()
        try:
            mp.wait(10)
        except subprocess.TimeoutExpired:
            mp.kill()
            mp.wait(5)
