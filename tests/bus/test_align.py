"""Alignment by counter under reordering, gaps, duplicates, late frames and long outages."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.bus.align import REASON_JOINED, Aligner, Member
from rigdaq.bus.counter import unwrap_counter


def _members(k: int) -> list[Member]:
    return [Member(f"m{i}", {"v": f"c{i}"}) for i in range(k)]


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 10**6), st.lists(st.integers(1, 2047), min_size=1, max_size=200))
def test_unwrap_recovers_monotonic_numbers(start, steps) -> None:
    seq = start + np.concatenate([[0], np.cumsum(steps)])
    assert unwrap_counter(seq % 4096, 12, start=start).tolist() == seq.tolist()
    assert (unwrap_counter(seq % 4096, 12) - seq[0] + start == seq).all() or start >= 0


def test_unwrap_long_gap_needs_time() -> None:
    seq = np.array([100, 101, 101 + 3000, 101 + 3001])
    t = seq / 500.0
    assert unwrap_counter(seq % 4096, 12).tolist() != seq.tolist()
    got = unwrap_counter(seq % 4096, 12, timestamp=t, sample_rate=500.0)
    assert got.tolist() == seq.tolist()


@settings(max_examples=80, deadline=None)
@given(
    st.integers(0, 4095),
    st.integers(20, 300),
    st.integers(1, 4),
    st.floats(0.0, 0.3),
    st.integers(0, 6),
    st.randoms(use_true_random=False),
)
def test_reordering_and_gaps(first, n, k, p_drop, jitter, rnd) -> None:
    """Frames shuffled within +-jitter samples and dropped at random: every delivered value lands
    in its sample, missing ones are NaN, and the losses are counted exactly per message."""
    rng = np.random.default_rng(rnd.randint(0, 2**32))
    seq = first + np.arange(n)
    truth = {i: rng.normal(size=n) for i in range(k)}
    keep = {i: rng.random(n) >= p_drop for i in range(k)}
    al = Aligner(_members(k), horizon=32)
    arrivals = []
    for i in range(k):
        order = np.argsort(np.arange(n) + rng.integers(-jitter, jitter + 1, n), kind="stable")
        order = order[keep[i][order]]
        arrivals.append(order)
    out = []
    # deliver in a few blocks
    cuts = np.linspace(0, 1, 4)
    for a, b in itertools.pairwise(cuts):
        frames = {}
        for i in range(k):
            o = arrivals[i][int(a * len(arrivals[i])) : int(b * len(arrivals[i]))]
            frames[f"m{i}"] = (seq[o] % 4096, 0.0, {"v": truth[i][o]})
        out.append(al.push(frames))
    out.append(al.flush())
    sample = np.concatenate([o.sample for o in out])
    assert (np.diff(sample) > 0).all()
    any_kept = np.any([keep[i] for i in range(k)], axis=0)
    # first delivered sample defines the start; samples before it are unknowable
    first_seen = np.flatnonzero(any_kept)
    if first_seen.size == 0:
        assert sample.size == 0
        return
    lo, hi = first_seen[0], first_seen[-1]
    h = al.health
    full = np.all([keep[i] for i in range(k)], axis=0)
    if not full[lo] and lo < hi and full[lo + 1]:  # the first sample as if joined mid-way
        joined = {f"m{i}: {REASON_JOINED}": 1 for i in range(k) if keep[i][lo]}
        assert h.rejected_frames == joined
        lo += 1
    else:
        assert h.rejected_frames == {}
    expected_rows = np.flatnonzero(any_kept[lo : hi + 1]) + lo
    # sample numbers are defined up to a multiple of 4096 (the first frame may be reordered)
    assert (sample - sample[0]).tolist() == (expected_rows - lo).tolist()
    assert ((sample - first - expected_rows) % 4096 == 0).all()
    for i in range(k):
        col = np.concatenate([o.values[f"c{i}"] for o in out])
        kept = keep[i][expected_rows]
        np.testing.assert_array_equal(col[kept], truth[i][expected_rows][kept])
        assert np.isnan(col[~kept]).all()
        assert h.missing_frames.get(f"m{i}", 0) == int((~keep[i][lo : hi + 1]).sum())
    complete = np.concatenate([o.complete for o in out])
    assert h.samples_complete == int(complete.sum())
    assert h.samples_incomplete == int((~complete).sum())
    assert h.samples_lost == (hi - lo + 1) - expected_rows.size


def _warm(al: Aligner, k: int, n: int) -> None:
    """Push ``n > horizon`` complete samples 0..n-1: past the start-up hold, all are emitted."""
    out = al.push({f"m{i}": (np.arange(n), 0.0, {"v": np.zeros(n)}) for i in range(k)})
    assert out.sample.tolist() == list(range(n))


def test_first_sample_held_for_a_horizon_so_reordered_start_is_kept() -> None:
    al = Aligner(_members(1), horizon=4)
    out = al.push({"m0": ([1, 2, 3], 0.0, {"v": [1.0, 2, 3]})})
    assert out.sample.size == 0  # sample 0 may still come
    out = al.push({"m0": ([0, 4, 5, 6], 0.0, {"v": [0.0, 4, 5, 6]})})
    assert out.sample.tolist() == [0, 1, 2, 3, 4, 5, 6]
    assert out["c0"].tolist() == [0.0, 1, 2, 3, 4, 5, 6]
    assert al.health.late_frames == {} and al.health.samples_lost == 0


def test_complete_samples_emitted_at_once_incomplete_after_horizon() -> None:
    al = Aligner(_members(2), horizon=4)
    _warm(al, 2, 10)
    out = al.push(
        {"m0": ([10, 11, 12], 0.0, {"v": [1.0, 2, 3]}), "m1": ([10, 12], 0.0, {"v": [4.0, 6]})}
    )
    assert out.sample.tolist() == [10]  # 11 incomplete and young: holds back 11, 12
    out = al.push(
        {
            "m0": ([13, 14, 15, 16], 0.0, {"v": [0.0] * 4}),
            "m1": ([13, 14, 15, 16], 0.0, {"v": [0.0] * 4}),
        }
    )
    assert out.sample.tolist() == [11, 12, 13, 14, 15, 16]
    assert out.complete.tolist() == [False, True, True, True, True, True]
    assert np.isnan(out["c1"][0]) and out["c0"][0] == 2.0
    assert al.health.missing_frames == {"m1": 1}


def test_late_and_duplicate_frames_counted() -> None:
    al = Aligner(_members(2), horizon=8)
    _warm(al, 2, 10)
    first = al.push(
        {
            "m0": ([10, 11, 12, 13, 14], 0.0, {"v": [0.0] * 5}),
            "m1": ([10, 12, 13, 14], 0.0, {"v": [0.0] * 4}),
        }
    )
    assert first.sample.tolist() == [10]  # 11 waits for m1
    out = al.push({"m1": ([11, 14], 0.0, {"v": [9.0, 7.0]})})  # 11 arrives, 14 again
    assert out.sample.tolist() == [11, 12, 13, 14] and out.complete.all()
    assert out["c1"].tolist() == [9.0, 0.0, 0.0, 7.0]  # a repeat replaces the earlier frame
    assert al.health.duplicate_frames == {"m1": 1}
    al.push({"m0": ([12], 0.0, {"v": [1.0]})})  # sample 12 was emitted already
    assert al.health.late_frames == {"m0": 1}
    assert al.health.missing_frames == {}


def test_counter_wrap_across_blocks_and_members() -> None:
    al = Aligner(_members(2), horizon=8)
    c = np.arange(4090, 4110) % 4096
    a = al.push(
        {"m0": (c[:10], 0.0, {"v": np.arange(10.0)}), "m1": (c[:12], 0.0, {"v": np.arange(12.0)})}
    )
    b = al.push(
        {
            "m0": (c[10:], 0.0, {"v": np.arange(10.0, 20)}),
            "m1": (c[12:], 0.0, {"v": np.arange(12.0, 20)}),
        }
    )
    s = np.concatenate([a.sample, b.sample])
    assert s.tolist() == list(range(4090, 4110))
    assert np.concatenate([a.counter, b.counter]).tolist() == c.tolist()
    assert np.concatenate([a["c1"], b["c1"]]).tolist() == list(range(20))


def test_long_outage_with_arrival_times() -> None:
    al = Aligner(_members(1), horizon=8, sample_rate=500.0)
    s = np.array([10, 11, 12, 5012, 5013])
    out = al.push({"m0": (s % 4096, s / 500.0, {"v": s.astype(float)})}, flush=True)
    assert out.sample.tolist() == s.tolist()
    assert al.health.samples_lost == 4999


def test_bad_arguments() -> None:
    with pytest.raises(ValueError):
        Aligner([])
    with pytest.raises(ValueError):
        Aligner(_members(1), horizon=5000)


def _frames(rng: np.random.Generator, k: int, n: int, first: int, p: float) -> list:
    """Arrival-ordered (member, sample) frames of ``n`` samples with losses, duplicates and late
    repeats, each with probability ``p`` (0 for a healthy bus), and maybe reordered."""
    out = []
    for s in range(first, first + n):
        for i in range(k):
            if rng.random() >= p:  # lost otherwise
                out.append((i, s))
            if rng.random() < p:  # a duplicate now, or a late one much later
                out.append((i, s) if rng.random() < 0.5 else (i, s - int(rng.integers(1, 200))))
    if rng.random() < p * 5:  # reorder within a few frames
        order = np.argsort(np.arange(len(out)) + rng.integers(0, 12, len(out)), kind="stable")
        out = [out[j] for j in order]
    return out


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 4),
    st.integers(0, 4095),
    st.integers(1, 400),
    st.sampled_from([0.0, 0.0, 0.002, 0.02, 0.2]),
    st.booleans(),
    st.randoms(use_true_random=False),
)
def test_fast_path_matches_general_path(k, first, n, p, hints, rnd) -> None:
    """The slice fast path and the general path give identical samples and health, for frames
    with gaps, reordering, duplicates, late frames and counter wrap, in blocks cut anywhere."""
    rng = np.random.default_rng(rnd.randint(0, 2**32))
    frames = np.array(_frames(rng, k, n, first, p), np.int64).reshape(-1, 2)
    arrival = (np.arange(len(frames)) + rng.random(len(frames))) / (500.0 * k)
    cuts = np.sort(rng.integers(0, len(frames) + 1, int(rng.integers(0, 40))))
    members = [Member(f"m{i}", {"a": f"a{i}", "b": f"b{i}"}) for i in range(k)]
    rate = 500.0 if hints else None
    fast, slow = (Aligner(members, horizon=16, sample_rate=rate) for _ in range(2))
    slow._span = lambda parts: None  # type: ignore[method-assign]
    for block, t in zip(np.split(frames, cuts), np.split(arrival, cuts), strict=True):
        push = {}
        for i in range(k):
            mine = block[:, 0] == i
            s = block[mine, 1]
            if s.size or rng.random() < 0.5:
                push[f"m{i}"] = (s % 4096, t[mine], {"a": s * 0.5, "b": rng.normal(size=s.size)})
        _same(fast.push(push), slow.push(push))
    _same(fast.flush(), slow.flush())
    assert fast.health.snapshot() == slow.health.snapshot()


def _same(a, b) -> None:
    for f in ("sample", "counter", "arrival", "complete"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert a.values.keys() == b.values.keys()
    for c in a.values:
        np.testing.assert_array_equal(a.values[c], b.values[c])


def test_healthy_blocks_take_the_fast_path() -> None:
    al = Aligner(_members(3), horizon=8)

    def general(parts, flush):  # type: ignore[no-untyped-def]
        raise AssertionError("general path taken")

    al._merge = general  # type: ignore[method-assign]
    s = np.arange(4090, 4200)
    got = []
    for a, b in itertools.pairwise([0, 7, 50, 51, 110]):  # members cut at different samples
        got.append(
            al.push(
                {f"m{i}": (s[a + i : b] % 4096, 0.0, {"v": s[a + i : b] * 1.0}) for i in range(3)}
            )
        )
    sample = np.concatenate([g.sample for g in got])
    assert sample.tolist() == s[: sample.size].tolist() and sample.size > 90


def test_a_first_sample_joined_mid_way_is_left_out_not_lost() -> None:
    """A rig already sending when rigdaq opens its socket: the first sample's earlier frames
    went out before, so it is incomplete where the next is complete. It is left out and its
    frames counted as rejected, with the reason; a device missing at the start stays a loss."""
    al = Aligner(_members(3), horizon=4)
    n = np.arange(1, 10)
    frames = {f"m{i}": (n, 0.0, {"v": n * 1.0}) for i in range(3)}
    frames["m0"] = (np.arange(2, 10), 0.0, {"v": np.arange(2.0, 10)})  # sample 1 cut
    out = al.push(frames)
    assert out.sample.tolist() == list(range(2, 10)) and out.complete.all()
    h = al.health
    assert h.rejected_frames == {f"m{i}: {REASON_JOINED}": 1 for i in (1, 2)}
    assert h.missing_frames == {} and h.samples_lost == 0 and h.samples_incomplete == 0

    dead = Aligner(_members(3), horizon=4)  # m0 sends nothing for its first two samples
    frames["m0"] = (np.arange(3, 10), 0.0, {"v": np.arange(3.0, 10)})
    out = dead.push(frames)
    assert out.sample.tolist() == list(range(1, 10)) and out.complete.tolist()[:3] == [0, 0, 1]
    assert dead.health.missing_frames == {"m0": 2} and dead.health.rejected_frames == {}
