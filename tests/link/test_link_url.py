"""parse_link_url: every accepted form, a table of malformed ones, and random text."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.errors import LinkError
from gcs.link.url import ACCEPTED_FORMS, DEFAULT_BAUD, LinkSpec, parse_link_url

ACCEPTED = [
    ("sitl", LinkSpec("sitl")),
    ("SITL", LinkSpec("sitl")),
    ("sitl://", LinkSpec("sitl")),
    ("udp://127.0.0.1:14550", LinkSpec("udp", host="127.0.0.1", port=14550)),
    ("udp://:14550", LinkSpec("udp", host="127.0.0.1", port=14550)),
    ("udp://localhost:14550", LinkSpec("udp", host="127.0.0.1", port=14550)),
    ("udpout://127.0.0.2:5", LinkSpec("udp", host="127.0.0.2", port=5)),
    ("udp://192.168.4.1:14550", LinkSpec("udp", host="192.168.4.1", port=14550)),
    ("udp://drone-7.local:14550", LinkSpec("udp", host="drone-7.local", port=14550)),
    ("udp://[::1]:14550", LinkSpec("udp", host="::1", port=14550)),
    ("udpin://127.0.0.1:14550", LinkSpec("udpin", host="127.0.0.1", port=14550)),
    ("udpin://:0", LinkSpec("udpin", host="127.0.0.1", port=0)),
    ("udpin://0.0.0.0:14550", LinkSpec("udpin", host="0.0.0.0", port=14550)),
    ("tcp://127.0.0.1:5760", LinkSpec("tcp", host="127.0.0.1", port=5760)),
    ("tcp://:5760/", LinkSpec("tcp", host="127.0.0.1", port=5760)),
    ("serial:///dev/ttyUSB0", LinkSpec("serial", path="/dev/ttyUSB0", baud=DEFAULT_BAUD)),
    ("serial:///dev/ttyACM0?baud=115200", LinkSpec("serial", path="/dev/ttyACM0", baud=115200)),
    ("serial://COM3?baud=9600", LinkSpec("serial", path="COM3", baud=9600)),
]


@pytest.mark.parametrize(("url", "expected"), ACCEPTED)
def test_accepted_forms(url, expected):
    spec = parse_link_url(url)
    assert (spec.scheme, spec.host, spec.port, spec.path, spec.baud) == (
        expected.scheme, expected.host, expected.port, expected.path, expected.baud)
    assert spec.url == url


def test_sitl_options_are_kept():
    spec = parse_link_url("sitl?seed=3&mode=realtime&step_ms=5&sensing=perfect&start=airborne&start_position=1,2,3")
    assert dict(spec.options) == {
        "seed": "3", "mode": "realtime", "step_ms": "5", "sensing": "perfect", "start": "airborne",
        "start_position": "1,2,3",
    }


def test_loopback_flag():
    assert parse_link_url("udp://:1").is_loopback
    assert parse_link_url("udp://[::1]:1").is_loopback
    assert not parse_link_url("udp://10.1.2.3:1").is_loopback
    assert parse_link_url("sitl").is_loopback


MALFORMED = [
    ("", "empty"),
    ("   ", "empty"),
    ("ftp://127.0.0.1:21", "unknown scheme 'ftp'"),
    ("udp://127.0.0.1", "port is missing"),
    ("udp://127.0.0.1:", "port is missing"),
    ("udp://127.0.0.1:abc", "port 'abc' is not a number"),
    ("udp://127.0.0.1:-1", "port '-1' is not a number"),
    ("udp://127.0.0.1:65536", "port 65536 is outside 1..65535"),
    ("udp://127.0.0.1:0", "port 0 is outside 1..65535"),
    ("tcp://127.0.0.1:70000", "outside 1..65535"),
    ("udpin://127.0.0.1:99999", "outside 0..65535"),
    ("udp://14550", "host is missing"),
    ("udp://", "needs HOST:PORT"),
    ("tcp://", "needs HOST:PORT"),
    ("udp://-bad-:1", "is not an IP address or host name"),
    ("udp://1.2.3:4", "is not an IP address or host name"),
    ("udp://999.1.1.1:4", "is not an IP address or host name"),
    ("udp://::1:14550", "IPv6 host must be in brackets"),
    ("udp://[::1:14550", "Invalid IPv6 URL"),
    ("udp://[zz]:1", "not appear to be an IPv4 or IPv6 address"),
    ("udp://me@127.0.0.1:1", "user names"),
    ("udp://127.0.0.1:1/path", "takes no path"),
    ("udp://127.0.0.1:1?x=1", "unknown option 'x'"),
    ("udp://127.0.0.1:1#frag", "fragments"),
    ("udp:127.0.0.1:14550", "'://'"),
    ("udpin:127.0.0.1:14550", "'://'"),
    ("127.0.0.1:14550", "no scheme"),
    ("serial://", "serial device is missing"),
    ("serial:///dev/ttyUSB0?baud=fast", "baud 'fast' is not a number"),
    ("serial:///dev/ttyUSB0?baud=", "baud '' is not a number"),
    ("serial:///dev/ttyUSB0?baud=-9600", "baud '-9600' is not a number"),
    ("serial:///dev/ttyUSB0?baud=1", "baud 1 is outside"),
    ("serial:///dev/ttyUSB0?parity=N", "unknown option 'parity'"),
    ("serial:///dev/ttyUSB0?baud=1&baud=2", "given twice"),
    ("sitl?speed=2", "unknown option 'speed' for sitl"),
    ("sitl?seed", "is not NAME=VALUE"),
    ("sitl://host", "sitl takes no host"),
    ("udp://127.0.0.1:1 2", "spaces"),
]


@pytest.mark.parametrize(("url", "fragment"), MALFORMED)
def test_malformed_forms(url, fragment):
    with pytest.raises(LinkError) as info:
        parse_link_url(url)
    message = str(info.value)
    assert fragment in message
    assert repr(url) in message  # names the URL as given
    assert ACCEPTED_FORMS in message  # and the accepted forms
    assert "\n" not in message


def test_non_text_is_a_link_error():
    with pytest.raises(LinkError, match="not text"):
        parse_link_url(14550)  # type: ignore[arg-type]


def _parse_or_error(text: str) -> tuple[LinkSpec | None, str]:
    try:
        return parse_link_url(text), ""
    except LinkError as e:  # anything else propagates and fails the test
        return None, str(e)


@settings(max_examples=1500, deadline=None)
@given(st.text(max_size=60))
def test_random_text_only_raises_link_error(text):
    spec, error = _parse_or_error(text)
    if spec is None:
        assert "\n" not in error
    else:
        assert spec.scheme in {"sitl", "udp", "udpin", "tcp", "serial"}


SCHEME_ALPHABET = st.sampled_from(["udp://", "udpin://", "tcp://", "serial://", "sitl", "sitl?", "udpout://", ""])


@settings(max_examples=1500, deadline=None)
@given(SCHEME_ALPHABET, st.text(alphabet="0123456789.:[]/?=&@#abcdefxyz-_%", max_size=40))
def test_url_like_text_only_raises_link_error(scheme, rest):
    spec, _error = _parse_or_error(scheme + rest)
    if spec is None:
        return
    if spec.scheme in {"udp", "tcp"}:
        assert spec.host
        assert 1 <= spec.port <= 65535
    elif spec.scheme == "udpin":
        assert 0 <= spec.port <= 65535
    elif spec.scheme == "serial":
        assert spec.path
        assert spec.baud >= 50


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from(["udp", "udpin", "tcp"]),
    st.ip_addresses(v=4).map(str),
    st.integers(1, 65535),
)
def test_valid_network_urls_round_trip(scheme, host, port):
    spec = parse_link_url(f"{scheme}://{host}:{port}")
    assert (spec.scheme, spec.host, spec.port) == (scheme, host, port)
