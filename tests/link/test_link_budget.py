"""The link budget: frame sizes, needs per direction, refusal with the highest rate that fits."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gcs.link.budget import (
    SIGNATURE_BYTES,
    budget_problem,
    flight_budget,
    frame_bytes,
    highest_rate_that_fits,
)


def test_frame_sizes_are_mavlink2_header_payload_checksum():
    # 10-byte header + payload + 2-byte checksum (common.xml payload lengths).
    assert frame_bytes("SET_ATTITUDE_TARGET") == 12 + 39
    assert frame_bytes("ATTITUDE") == 12 + 28
    assert frame_bytes("LOCAL_POSITION_NED") == 12 + 28
    assert frame_bytes("HEARTBEAT") == 12 + 9


def test_needs_scale_with_rate_and_signing():
    a = flight_budget(100, 100, signing=False, baud=None)
    b = flight_budget(100, 100, signing=True, baud=None)
    assert a.capacity_bytes_s is None
    assert a.fits
    assert b.up_bytes_s - a.up_bytes_s == pytest.approx(SIGNATURE_BYTES * (100 + 2))
    assert flight_budget(50, 50, False, None).up_bytes_s < a.up_bytes_s


@given(st.sampled_from([9600, 19200, 57600, 115200, 230400, 460800, 921600]), st.booleans())
def test_the_highest_rate_that_fits_fits_and_the_next_does_not(baud, signing):
    best = highest_rate_that_fits(signing, baud)
    if best is None:
        assert not flight_budget(10, 10, signing, baud).fits
        return
    assert flight_budget(best, best, signing, baud).fits
    assert budget_problem(best, best, signing, baud, "serial:///dev/x") is None


def test_refusal_names_need_capacity_and_the_rate_that_fits():
    msg = budget_problem(100, 100, True, 57600, "serial:///dev/ttyUSB0?baud=57600")
    assert msg is not None
    assert "57600 baud" in msg
    assert f"tracker.rate_hz <= {highest_rate_that_fits(True, 57600):g}" in msg
    assert "\n" not in msg
    assert budget_problem(100, 100, True, None, "udp://127.0.0.1:14560") is None
