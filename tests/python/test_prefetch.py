"""Frames read ahead (glc_slam.datasets.prefetch): same frames in the same order as reading in
the loop, errors where their frame is, nothing left running after an early stop, and a run
whose trajectory does not depend on read-ahead."""

import threading
import time

import numpy as np
import pytest

from glc_slam.app.run import run
from glc_slam.datasets.prefetch import read_ahead
from test_robustness import _config


@pytest.mark.parametrize("depth", [0, 1, 3])
def test_frames_come_in_order_and_complete(depth):
    def load(position):
        time.sleep(0.001 * (position % 3))  # out-of-order completion would show
        return position * 10

    assert list(read_ahead(load, range(7), depth)) == [(p, p * 10) for p in range(7)]


def test_loads_run_ahead_of_the_consumer_in_another_thread():
    threads, started = [], []

    def load(position):
        threads.append(threading.get_ident())
        started.append(position)
        return position

    frames = read_ahead(load, range(10), depth=3)
    assert next(frames) == (0, 0)
    time.sleep(0.05)
    assert started[:4] == [0, 1, 2, 3]  # three ahead of the frame being processed
    assert set(threads) != {threading.get_ident()}
    frames.close()


def test_an_error_is_raised_at_its_frame_and_later_loads_stop():
    def load(position):
        if position == 2:
            raise RuntimeError("frame 2 is broken")
        return position

    frames = read_ahead(load, range(100), depth=2)
    assert [next(frames), next(frames)] == [(0, 0), (1, 1)]
    with pytest.raises(RuntimeError, match="frame 2 is broken"):
        next(frames)


def test_closing_early_cancels_the_queue():
    started = []

    def load(position):
        started.append(position)
        time.sleep(0.01)
        return position

    frames = read_ahead(load, range(1000), depth=4)
    next(frames)
    frames.close()
    count = len(started)
    time.sleep(0.05)
    assert len(started) == count <= 6


def test_negative_depth_is_refused():
    with pytest.raises(ValueError, match="depth"):
        list(read_ahead(lambda p: p, range(3), -1))


def test_a_run_does_not_depend_on_reading_ahead(tmp_path):
    trajectories = []
    for depth in (0, 3):
        config = _config("data.max_frames=8", f"data.prefetch={depth}")
        run(config, tmp_path / f"prefetch_{depth}", progress=None)
        trajectories.append(np.loadtxt(tmp_path / f"prefetch_{depth}" / "traj_est.txt"))
    np.testing.assert_array_equal(trajectories[0], trajectories[1])
