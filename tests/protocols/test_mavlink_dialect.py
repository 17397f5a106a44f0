"""The shared dialect loader gives MAVLink 2 common frames and robust parsing."""

from protocols.mavlink_dialect import mavlink, new_codec


def test_frames_are_mavlink2_and_round_trip():
    tx = new_codec(1, 1)
    msg = tx.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0)
    buf = msg.pack(tx)
    assert buf[0] == 0xFD  # MAVLink 2 start byte
    rx = new_codec(255, 190)
    out = rx.parse_buffer(buf)
    assert len(out) == 1
    assert out[0].get_type() == "HEARTBEAT"
    assert out[0].type == mavlink.MAV_TYPE_QUADROTOR


def test_garbage_becomes_bad_data_not_exception():
    rx = new_codec(255, 190)
    out = rx.parse_buffer(b"\xfd\x09\x00\x00\x00\x01\x01\x00\x00\x00garbage-bytes-here") or []
    assert all(m.get_type() == "BAD_DATA" for m in out)


def test_reset_parser_lets_the_next_datagram_parse_on_its_own():
    from protocols.mavlink_dialect import reset_parser

    tx = new_codec(1, 1)
    frame = tx.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0).pack(tx)
    rx = new_codec(255, 190)
    assert not rx.parse_buffer(frame[:7])  # a truncated frame leaves bytes in the parser
    assert len(rx.buf) - rx.buf_index > 0
    reset_parser(rx)
    out = rx.parse_buffer(frame)
    assert [m.get_type() for m in out] == ["HEARTBEAT"]
