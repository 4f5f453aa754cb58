"""The streaming resampler gives what resampling the whole series at once gives."""

import numpy as np
import pytest

from mrfdct_ros.bags.errors import BagError
from mrfdct_ros.bags.grid import UniformGrid

DT = 0.001


def resample_whole(series, dt, max_gap_factor=3.0, min_duration_s=0.0):
    """Reference: the whole-series algorithm (intervals, their intersection, one interp)."""
    covered = None
    for t, _ in series.values():
        breaks = np.flatnonzero(np.diff(t) > max_gap_factor * dt)
        bounds = zip(np.r_[0, breaks + 1], np.r_[breaks, len(t) - 1], strict=True)
        runs = [(t[a], t[b]) for a, b in bounds if b > a]
        covered = runs if covered is None else [
            (max(a0, b0), min(a1, b1)) for a0, a1 in covered for b0, b1 in runs
            if max(a0, b0) < min(a1, b1)]
    out = []
    for index, (start, stop) in enumerate(covered):
        n = int(np.floor((stop - start) / dt + 1e-9)) + 1
        if n < 2 or (n - 1) * dt < min_duration_s:
            continue
        grid = start + dt * np.arange(n)
        out.append((index, start, {c: np.interp(grid, t, v) for c, (t, v) in series.items()}))
    return out, len(covered)


def stream(series, dt, chunk_sizes, rng, max_gap_factor=3.0, min_duration_s=0.0):
    """Feed the channels in random chunks, interleaved in time order like a bag."""
    grid = UniformGrid({c: c for c in series}, dt, max_gap_factor, min_duration_s)
    pieces = []
    for channel, (t, v) in series.items():
        cuts = np.cumsum(rng.integers(1, chunk_sizes, size=len(t)))
        cuts = np.r_[0, cuts[cuts < len(t)], len(t)]
        pieces += [(t[a], channel, t[a:b], v[a:b])
                   for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    pieces.sort(key=lambda p: p[0])
    blocks = []
    for _, channel, t, v in pieces:
        blocks += grid.add(channel, t, v)
    blocks += grid.finish()
    segments = {}
    for block in blocks:
        index, start, parts, ended = segments.setdefault(block.interval,
                                                         [block.interval, block.t0_s, [], []])
        assert sum(len(p['a']) for p in parts) == block.first
        parts.append(block.values)
        ended.append(block.last)
    result = []
    for index, start, parts, ended in segments.values():
        assert ended[-1] and not any(ended[:-1])
        result.append((index, start, {c: np.concatenate([p[c] for p in parts])
                                      for c in series}))
    return result, grid.intervals


def jittered(rng, t0, n, dt, skip=()):
    t = t0 + dt * np.arange(n) + rng.uniform(-0.2, 0.2, n) * dt
    keep = np.ones(n, bool)
    for lo, hi in skip:
        keep[lo:hi] = False
    return t[keep]


@pytest.mark.parametrize('seed', range(6))
def test_streaming_equals_whole_series(seed):
    rng = np.random.default_rng(seed)
    n = 30_000
    a = jittered(rng, 10.0, n, DT, skip=[(5000, 5100), (20_000, 20_004)])
    b = jittered(rng, 10.0123, n // 2, 2 * DT, skip=[(9000, 9100)])
    c = np.sort(rng.uniform(10.0, 40.0, 40_000))  # another rate, no gaps
    series = {'a': (a, np.sin(a)), 'b': (b, np.cos(b)), 'c': (c, c**2)}
    expected, count = resample_whole(series, DT, max_gap_factor=5.0,
                                     min_duration_s=0.05 * (seed % 3))
    got, got_count = stream(series, DT, [20, 50, 5000, 70_000][seed % 4], rng,
                            max_gap_factor=5.0, min_duration_s=0.05 * (seed % 3))
    assert got_count == count and len(got) == len(expected) >= 3
    for (i, start, values), (j, start2, values2) in zip(expected, got, strict=True):
        assert (i, start) == (j, start2)
        for channel in series:
            assert np.array_equal(values[channel], values2[channel])


def test_short_interval_is_dropped_and_nothing_waits_behind_it():
    t = np.r_[np.arange(100) * DT, 1.0 + np.arange(3) * DT, 2.0 + np.arange(2000) * DT]
    grid = UniformGrid({'x': 'x'}, DT, min_duration_s=0.05)
    blocks = grid.add('x', t, t) + grid.finish()
    lengths = {}
    for block in blocks:
        lengths[block.interval] = lengths.get(block.interval, 0) + len(block.values['x'])
    assert lengths == {0: 100, 2: 2000} and grid.intervals == 3


def test_memory_holds_only_the_lag_between_channels():
    grid = UniformGrid({'x': 'x', 'y': 'y'}, DT)
    for k in range(200):
        t = (k * 1000 + np.arange(1000)) * DT
        grid.add('x', t, t)
        grid.add('y', t, -t)
        assert max(len(s.t) for s in grid.channels.values()) <= 1001
        assert max(len(s.runs) for s in grid.channels.values()) == 1


def test_errors_name_the_channel_and_message():
    grid = UniformGrid({'x': 'bag: channel x (/m:x)'}, DT)
    grid.add('x', np.arange(5) * DT, np.zeros(5))
    with pytest.raises(BagError, match=r'bag: channel x \(/m:x\): timestamps go backwards at '
                                       r'message 6 \(0\.005000000 s, then 0\.004500000 s\)'):
        grid.add('x', np.array([0.005, 0.0045]), np.zeros(2))
    grid = UniformGrid({'x': 'x'}, DT)
    grid.add('x', np.arange(5) * DT, np.zeros(5))
    with pytest.raises(BagError, match=r'non-finite value at t = 0\.006000 s \(message 6\)'):
        grid.add('x', np.array([0.005, 0.006]), np.array([1.0, np.inf]))
    with pytest.raises(BagError, match='sample time must be positive'):
        UniformGrid({'x': 'x'}, 0.0)


def test_repeated_stamps_across_chunks_keep_the_first():
    grid = UniformGrid({'x': 'x'}, DT)
    blocks = grid.add('x', np.array([0.0, 0.001]), np.array([1.0, 2.0]))
    blocks += grid.add('x', np.array([0.001, 0.001, 0.002]), np.array([9.0, 9.0, 3.0]))
    blocks += grid.finish()
    assert np.concatenate([b.values['x'] for b in blocks]).tolist() == [1.0, 2.0, 3.0]
