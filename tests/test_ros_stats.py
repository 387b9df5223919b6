"""rollnoise_ros.stats (no ROS): what the simulator published and how late, what a consumer lost
(publisher sequence numbers) and how far behind it ran."""

import numpy as np
import pytest

from rollnoise_ros.stats import Intake, StreamStats

S = 10**9


def test_sequence_gaps_are_counted_per_topic():
    k = Intake()
    for seq in (1, 2, 3, 7, 8, 20):
        k.add("/a", seq, 0, 0)
    for seq in (5, 6):
        k.add("/b", seq, 0, 0)  # the first number seen is the reference, not a loss
    assert k.topics["/a"].lost == 3 + 11 and k.topics["/a"].gaps == 2
    assert k.topics["/b"].lost == 0 and k.lost == 14
    assert k.window() == (14, 0.0) and k.window() == (0, 0.0)
    assert k.add("/a", 22, 0, 0) == 1 and k.window()[0] == 1


def test_restarted_publisher_and_several_publishers_are_not_losses():
    k = Intake()
    for seq in (10, 11, 1, 2):  # a new writer starts at 1 again
        k.add("/a", seq, 0, 0)
    assert k.lost == 0 and k.topics["/a"].restarts == 1
    k.publishers("/b", 2)  # interleaved numbers of two writers say nothing about losses
    for seq in (1, 1, 2, 5, 3):
        k.add("/b", seq, 0, 0)
    assert k.lost == 0 and not k.summary()["topics"]["/b"]["loss_counted"]
    k.publishers("/b", 1)
    k.add("/b", 40, 0, 0)
    k.add("/b", 42, 0, 0)
    assert k.lost == 1
    assert k.add("/c", None, 0, 0) == 0 and k.topics["/c"].messages == 1  # no numbers (EventsExecutor)


def test_lag_is_callback_time_minus_reception():
    k = Intake()
    k.add("/a", 1, 100 * S, 100 * S + S // 10)
    k.add("/a", 2, 101 * S, 103 * S)
    assert k.window() == (0, 2.0)
    k.add("/a", 3, 104 * S, 104 * S)
    assert k.window() == (0, 0.0) and k.lag_max_s == 2.0
    assert k.summary()["lag_max_s"] == 2.0


def test_stream_stats_count_late_chunks_and_real_time_factor():
    st = StreamStats(25600.0, 1024, late_after_s=0.01)
    st.t_start = 10.0
    for lateness in [0.0] * 45 + [0.005, 0.011, 0.05, 0.002, 0.0]:
        st.published(lateness)
    st.t_end = 12.5  # 50 chunks = 2.0 s of samples in 2.5 s
    s = st.summary()
    assert s["chunks_per_topic"] == 50 and s["samples"] == 51200 and s["simulated_s"] == 2.0
    assert s["real_time_factor"] == pytest.approx(0.8, rel=1e-12)
    assert s["late_chunks"] == 2 and s["late_fraction"] == pytest.approx(0.04)
    assert s["lateness_max_ms"] == pytest.approx(50.0)
    lat = np.array([0.0] * 45 + [0.005, 0.011, 0.05, 0.002, 0.0])
    assert s["lateness_p99_ms"] == pytest.approx(1e3 * np.percentile(lat, 99))


def test_stream_stats_ring_keeps_the_last_chunks_and_unpaced_has_no_lateness():
    st = StreamStats(1000.0, 10, late_after_s=0.01, window=4)
    for lateness in (0.5, 0.5, 0.5, 0.001, 0.002, 0.003, 0.004):
        st.published(lateness)
    s = st.summary()
    assert s["lateness_p50_ms"] == pytest.approx(2.5)  # of the last 4 only
    assert s["late_chunks"] == 3 and s["lateness_max_ms"] == pytest.approx(500.0)  # counted over all
    free = StreamStats(1000.0, 10, 0.01)
    for _ in range(3):
        free.published(None)
    free.flow_wait(0)
    free.flow_wait(2)
    f = free.summary()
    assert f["late_fraction"] is None and f["lateness_max_ms"] is None and f["lateness_p99_ms"] is None
    assert (f["flow_control_waits"], f["flow_control_timeouts"]) == (2, 2)


def test_stream_stats_window_is_the_rate_since_the_last_call():
    st = StreamStats(25600.0, 1024, 0.01)
    st.window(now=100.0)
    for _ in range(25):
        st.published(0.02)  # 1 s of samples, all late
    assert st.window(now=100.5) == (pytest.approx(2.0), 25)
    assert st.window(now=101.5) == (0.0, 0)


def test_a_loss_is_reported_for_the_hold_time_then_no_more():
    """Intake.window(hold_s): the losses reported within the last hold_s count in every
    report, and drop out once they are older (a WARN outlives a lost diagnostics message)."""
    k = Intake()
    k.add("/a", 1, 0, 0)
    k.add("/a", 5, 0, 0)  # 3 lost
    assert k.window(5.0, now=100.0)[0] == 3
    k.add("/a", 8, 0, 0)  # 2 more
    assert k.window(5.0, now=102.0)[0] == 5
    assert k.window(5.0, now=104.9)[0] == 5
    assert k.window(5.0, now=105.5)[0] == 2  # the first loss is older than 5 s
    assert k.window(5.0, now=107.5)[0] == 0
    assert k.lost == 5
