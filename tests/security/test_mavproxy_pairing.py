"""Pairing with MAVProxy: `gcs keygen --passphrase` writes MAVProxy's key for a passphrase; MAVProxy (the
real one, headless, loopback) given that passphrase reads the parameters of an emulator signed with the
key file, and every frame it sent passed the emulator's signature check."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from MAVProxy.modules.mavproxy_signing import SigningModule

from gcs.errors import LinkError
from gcs.link.passphrase import key_from_passphrase
from protocols.signing import passphrase_key
from tests.mavproxy_helpers import Lines, start_mavproxy
from tests.processes import ROOT, start_emulator_udp, stop_with_stats

PASSPHRASE = "correct-horse-battery-staple-42"


def test_the_key_is_mavproxys_key_for_the_passphrase():
    for phrase in (PASSPHRASE, "x" * 16, "~!@#$%^&*()_+{}|:<>?0123456789"):
        assert passphrase_key(phrase) == SigningModule.passphrase_to_key(None, phrase)  # MAVProxy's own code


@pytest.mark.parametrize(("phrase", "needle"), [("", "no passphrase"), ("short", "at least 16"),
                                                 ("has a space in it ok", "without spaces"),
                                                 ("ünïcode-passphrase-x", "printable ASCII")])
def test_passphrases_mavproxy_cannot_take_are_refused(phrase, needle):
    with pytest.raises(LinkError, match=needle):
        key_from_passphrase(phrase)


def test_mavproxy_with_the_passphrase_reads_the_parameters_of_a_signed_emulator(tmp_path):
    key = tmp_path / "pair.key"
    r = subprocess.run([sys.executable, "-m", "gcs.cli", "keygen", str(key), "--passphrase"], cwd=ROOT,
                       input=PASSPHRASE + "\n", capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 0, r.stderr
    assert PASSPHRASE not in r.stdout + r.stderr  # never echoed
    assert key.read_bytes() == passphrase_key(PASSPHRASE)
    assert oct(key.stat().st_mode & 0o777) == "0o600"
    emu, port = start_emulator_udp("--mode", "realtime", "--sensing", "perfect", "--key-file", str(key))
    home = tmp_path / "home"
    (home / ".mavproxy").mkdir(parents=True)
    keys = home / ".mavproxy" / "signing.keys"  # MAVProxy's per-device passphrases: "HOST:PORT PASSPHRASE"
    keys.write_text(f"127.0.0.1:{port} {PASSPHRASE}\n")
    keys.chmod(0o600)
    mp = start_mavproxy(f"udpout:127.0.0.1:{port}", tmp_path, home)
    try:
        out = Lines(mp.stdout)
        assert out.wait_for("Detected vehicle 1:1", 30) is not None, out.all[-20:]
        assert out.wait_for("Received 28 parameters", 30) is not None, out.all[-20:]
        mp.stdin.write("param show RATE_RLL_KD\n")
        mp.stdin.flush()
        line = out.wait_for("RATE_RLL_KD", 10)
        assert line is not None, out.all[-20:]
        assert float(line.split()[-1]) == 2.5, out.all[-20:]
    finally:
        mp.kill()  # a third-party client: nothing of its state matters here, and terminate() takes ~10 s
        mp.wait(10)
        stats = stop_with_stats(emu)
    assert stats is not None
    assert stats["sig_refused"] == 0, stats  # MAVProxy signed everything it sent with the same key
    assert stats["signing"]["goodsig"] == stats["rx_messages"] > 0


def test_mavproxy_without_the_passphrase_gets_nothing_from_a_signed_emulator(tmp_path):
    key = tmp_path / "pair.key"
    key.write_bytes(passphrase_key(PASSPHRASE))
    key.chmod(0o600)
    emu, port = start_emulator_udp("--mode", "realtime", "--sensing", "perfect", "--key-file", str(key))
    home = tmp_path / "home"
    home.mkdir()
    mp = start_mavproxy(f"udpout:127.0.0.1:{port}", tmp_path, home)
    try:
        out = Lines(mp.stdout)
        assert out.wait_for("Detected vehicle", 4) is None  # the vehicle stays silent to it
    finally:
        mp.kill()  # a third-party client: nothing of its state matters here, and terminate() takes ~10 s
        mp.wait(10)
        stats = stop_with_stats(emu)
    assert stats["rx_messages"] == 0
    assert stats["signing"]["unsigned_rejected"] >= 2  # its heartbeats, refused
    assert Path(key).read_bytes() == passphrase_key(PASSPHRASE)
