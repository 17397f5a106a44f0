"""The pairing rule both ends follow (protocols/pairing.py), with the clock passed in."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from protocols.pairing import NO_PAIRING_KINDS, PAIR_RELEASE_S, Pairing

GCS, OTHER = (255, 190), (254, 190)


def test_pairs_with_the_first_sender_and_refuses_others_while_it_speaks():
    p = Pairing()
    assert p.accept(GCS, "HEARTBEAT", 0.0)
    assert p.paired == GCS
    assert not p.accept(OTHER, "SET_ATTITUDE_TARGET", 0.5)
    assert p.accept(GCS, "SET_ATTITUDE_TARGET", 0.9)
    # 1.0 s after the last frame (not the first) from the paired sender: still paired
    assert not p.accept(OTHER, "HEARTBEAT", 0.9 + PAIR_RELEASE_S)
    assert p.paired == GCS


def test_released_after_the_paired_sender_is_silent_longer_than_pair_release_s():
    p = Pairing()
    assert p.accept(GCS, "HEARTBEAT", 10.0)
    assert not p.accept(OTHER, "HEARTBEAT", 10.0 + PAIR_RELEASE_S)  # exactly the limit: not yet
    assert p.accept(OTHER, "HEARTBEAT", 10.0 + PAIR_RELEASE_S + 1e-6)
    assert p.paired == OTHER
    assert not p.accept(GCS, "SET_ATTITUDE_TARGET", 10.0 + PAIR_RELEASE_S + 0.01)  # the old one is now the other


def test_refused_frames_do_not_keep_a_pairing_alive_and_the_paired_sender_can_return():
    p = Pairing()
    p.accept(GCS, "HEARTBEAT", 0.0)
    for t in (0.3, 0.6, 0.9):
        assert not p.accept(OTHER, "HEARTBEAT", t)
    assert p.accept(GCS, "HEARTBEAT", 5.0)  # nobody else paired meanwhile: it simply pairs again
    assert p.paired == GCS


def test_radio_status_passes_but_never_pairs():
    assert "RADIO_STATUS" in NO_PAIRING_KINDS
    p = Pairing()
    assert p.accept(OTHER, "RADIO_STATUS", 0.0)
    assert p.paired is None
    assert not p.is_paired_with(OTHER)
    assert p.accept(GCS, "HEARTBEAT", 0.1)
    assert not p.accept(OTHER, "RADIO_STATUS", 0.2)  # once paired, another sender's RADIO_STATUS is refused
    assert p.accept(GCS, "RADIO_STATUS", 0.3)
    assert p.is_paired_with(GCS)


senders = st.sampled_from([(255, 190), (254, 190), (255, 191), (1, 1)])
kinds = st.sampled_from(["HEARTBEAT", "SET_ATTITUDE_TARGET", "RADIO_STATUS", "TIMESYNC"])


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(senders, kinds, st.floats(0.0, 2.5)), min_size=1, max_size=40))
def test_the_rule_against_a_model_of_it(frames):
    """Random frames at increasing times: the class agrees with the rule written out as a reference."""
    p = Pairing()
    paired, last, now = None, float("-inf"), 0.0
    for src, kind, dt in frames:
        now += dt
        if paired is not None and src != paired and now - last > PAIR_RELEASE_S:
            paired = None
        if paired is None and kind in NO_PAIRING_KINDS:
            want = True
        else:
            paired = paired or src
            want = src == paired
            if want:
                last = now
        assert p.accept(src, kind, now) == want
        assert p.paired == paired
        # invariant: while paired, a different sender is never accepted unless the pairing was released
        if p.paired is not None and want:
            assert src == p.paired or kind in NO_PAIRING_KINDS
