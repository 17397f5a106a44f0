"""The real-time loop's warning on the terminal (gcs/runtime/verdict.py loop_warning): said when ticks were
skipped or the lateness p99 passed half a period, never for lockstep or a loop that kept its rate."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.runtime.verdict import LATE_P99_PERIODS, loop_warning


def summary(mode: str = "realtime", rate: float = 100.0, overruns: int = 0, p99: float | None = 0.8,
            worst: float | None = 3.0, ticks: int | None = 1500) -> dict:
    return {"mode": mode, "ticks": ticks,
            "loop": {"rate_hz": rate, "overruns": overruns,
                     "jitter_ms": {"median": 0.3 if p99 is not None else None, "p99": p99, "max": worst}}}


def test_a_loop_that_kept_its_rate_or_a_lockstep_flight_says_nothing():
    assert loop_warning(summary()) is None
    assert loop_warning(summary(mode="lockstep", overruns=50, p99=40.0)) is None
    assert loop_warning(summary(p99=None, worst=None)) is None  # nothing measured: nothing said
    assert loop_warning({"mode": "realtime"}) is None  # a record without a loop (an early error)


def test_skipped_ticks_and_a_late_p99_are_said_with_the_figures_and_the_fix():
    w = loop_warning(summary(overruns=186, p99=20.3, worst=55.9))
    assert w is not None
    assert w.startswith("warning: the real-time loop did not keep 100 Hz: 186 tick(s) skipped of 1686")
    assert "lateness p99 20.3 ms, max 55.9 ms" in w
    assert "fewer vehicles per ground-station process" in w
    assert "\n" not in w
    assert loop_warning(summary(overruns=0, p99=5.1)) is not None  # over half the 10 ms period
    assert loop_warning(summary(overruns=0, p99=4.9)) is None
    assert "skipped of" not in loop_warning(summary(overruns=3, ticks=None))
    bare = loop_warning(summary(overruns=3, p99=None, worst=None))
    assert "3 tick(s) skipped of 1503; this computer" in bare  # no figures measured: none printed


@given(rate=st.sampled_from([25.0, 50.0, 100.0, 200.0, 500.0]), overruns=st.integers(0, 10_000),
       p99=st.floats(0.0, 500.0), extra=st.floats(0.0, 500.0))
@settings(max_examples=300, deadline=None)
def test_the_warning_is_said_exactly_when_ticks_were_skipped_or_p99_passed_half_a_period(rate, overruns, p99, extra):
    w = loop_warning(summary(rate=rate, overruns=overruns, p99=p99, worst=p99 + extra))
    expected = overruns > 0 or p99 > LATE_P99_PERIODS * 1e3 / rate
    assert (w is not None) == expected
    if w is not None:
        assert f"{overruns} tick(s) skipped" in w
