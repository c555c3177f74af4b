"""Sequence numbers of the MWD samples: repeats refused, wraparound at the link's width,
gaps and reordering counted; worked out by hand."""

from __future__ import annotations

from controller.clock_sync import ClockSyncSettings
from controller.config import ControllerConfig
from controller.runtime import ControllerRuntime
from controller.safety import RateLimit, SequenceCheck
from controller.service_settings import LoopSettings
from rigkit.telemetry import TraceSink
from rigkit.transport.channel import InMemoryChannel
from rigkit.transport.links import MwdLinkSettings, mwd_link
from rigkit.wire import BitMeasurement, encode_mwd_frames

MS = 1_000_000


def test_a_repeat_within_the_window_is_refused_whatever_its_timestamp():
    check = SequenceCheck(256, repeat_window_s=0.25)
    assert check.refusal(7, 0) is None
    assert check.refusal(7, 100 * MS) == "repeated_sequence"
    assert check.refusal(8, 101 * MS) is None
    assert check.refusal(7, 251 * MS) is None  # past the window: a wrapped counter's 7


def test_the_counter_wraps_at_the_links_width_without_a_gap():
    for modulo in (256, 1 << 32):
        check = SequenceCheck(modulo)
        for k, seq in enumerate((modulo - 2, modulo - 1, 0, 1)):
            assert check.refusal(seq, k * 5 * MS) is None
        assert check.gaps == 0 and check.reordered == 0
    check = SequenceCheck(256)
    assert check.refusal(300, 0) is None and check.refusal(44, MS) == "repeated_sequence"


def test_lost_samples_count_as_gaps_and_late_ones_as_reordered():
    check = SequenceCheck(256)
    for k, seq in enumerate((250, 251, 255, 3, 2)):  # 252-254 and 0-1 lost, 2 late
        assert check.refusal(seq, k * 5 * MS) is None
    assert check.gaps == 3 + 3  # 252, 253, 254 and then 0, 1, 2 (2 comes after all)
    assert check.reordered == 1


def test_a_replayed_can_frame_is_refused_by_the_runtime():
    config = ControllerConfig(
        loop=LoopSettings(mode="lockstep"),
        mwd=MwdLinkSettings("can"),
        clock=ClockSyncSettings(method="none"),  # the tool's clock is not the point here
    )
    mwd: InMemoryChannel[object] = InMemoryChannel()
    runtime = ControllerRuntime(config, mwd, None, InMemoryChannel(), TraceSink("", "seq"))
    real = encode_mwd_frames(BitMeasurement(10 * MS, 5, 12.0, 0.0, 0.0))[0]
    forged = encode_mwd_frames(BitMeasurement(12 * MS, 5, 16.0, 0.0, 0.0))[0]
    out_of_range = encode_mwd_frames(BitMeasurement(13 * MS, 6, 1e6, 0.0, 0.0))[0]
    following = encode_mwd_frames(BitMeasurement(15 * MS, 6, 12.0, 0.0, 0.0))[0]
    for frame in (real, forged, out_of_range, following):
        mwd.send(frame)
    runtime.poll_inputs(20 * MS)
    rejected = runtime.core.rejected
    assert runtime.core.accepted == 2
    assert rejected["repeated_sequence"] == 1
    # refused for its value, it did not take seq 6 from the real sample that followed
    assert rejected["out_of_range"] == 1


def test_a_moved_clock_estimate_does_not_make_the_next_samples_jumps():
    """One-way: the first samples come 300 ms late, then 30 ms (the estimate moves 270 ms).
    The bit accelerates at 20 rad/s^2; judged against the last sample of the old frame, the
    next ones would look faster than any bit (a run of them: a distrusted MWD)."""
    config = ControllerConfig(
        loop=LoopSettings(mode="lockstep"),
        mwd=MwdLinkSettings("can"),
        clock=ClockSyncSettings(method="one_way", link_latency_s=0.0, one_way_tolerance_s=1.0),
    )
    mwd: InMemoryChannel[object] = InMemoryChannel()
    runtime = ControllerRuntime(config, mwd, None, InMemoryChannel(), TraceSink("", "seq"))
    for k in range(200):
        taken = k * 5 * MS
        late = 300 * MS if k < 100 else 30 * MS
        frame = encode_mwd_frames(
            BitMeasurement(taken, k % 256, 2.0 + 20.0 * taken * 1e-9, 0.0, 0.0)
        )
        mwd.send(frame[0])
        runtime.poll_inputs(taken + late)
    assert runtime.core.rejected["implausible_jump"] == 0
    # the samples the new frame puts before those already taken are duplicates of them
    assert runtime.core.accepted + runtime.core.rejected["duplicate"] == 200


def test_the_zenoh_link_carries_the_counter_past_2_to_the_32():
    link = mwd_link("zenoh")
    (item,) = link.encode(BitMeasurement(1, 2**32 + 5, 3.0, 0.0, 0.0), False)
    assert link.decode(item, 0).seq == 5


def test_a_flood_beyond_the_rate_limit_is_refused_a_batch_within_it_is_not():
    bucket = RateLimit(100.0)  # 100 a second, bursts of 100
    assert all(bucket.allow(0) for _ in range(100))  # a buffered batch after a dropout
    assert not bucket.allow(0)
    assert bucket.allow(10 * MS) and not bucket.allow(10 * MS)  # one more each 10 ms
    # a 1 MHz flood from 10 ms to 20 ms inclusive: the bucket refills one token, at 20 ms
    flood = sum(bucket.allow(10 * MS + k * 1000) for k in range(10_001))
    assert flood == 1


def test_refusals_of_each_kind_are_events_at_each_decade():
    config = ControllerConfig(
        loop=LoopSettings(mode="lockstep"),
        mwd=MwdLinkSettings("can"),
        clock=ClockSyncSettings(method="none"),
    )
    mwd: InMemoryChannel[object] = InMemoryChannel()
    runtime = ControllerRuntime(config, mwd, None, InMemoryChannel(), TraceSink("", "seq"))
    events = []
    for k in range(150):  # the same frame again and again: 149 repeats
        mwd.send(encode_mwd_frames(BitMeasurement(10 * MS, 5, 12.0, 0.0, 0.0))[0])
        runtime.poll_inputs(20 * MS + k)
        events += runtime.step(20 * MS + k, k).events
    refused = [e for e in events if e.startswith("refused inputs")]
    assert refused == [
        "refused inputs: 1 repeated_sequence",
        "refused inputs: 10 repeated_sequence",
        "refused inputs: 100 repeated_sequence",
    ]
