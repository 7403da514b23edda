"""The performance indexes (62)-(64) and the start/after split on sequences with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ehss.studies.metrics import START_S, start_and_after_max_deg, tracking_metrics


def test_indexes_of_a_known_error_and_input() -> None:
    e1 = np.radians([0.0, -1.0, 2.0, -3.0])  # |e1| = 0, 1, 2, 3 deg
    u = np.array([0.0, 1.0, 0.0, 1.0])  # du = 1, -1, 1; second differences -2, 2
    m = tracking_metrics(e1, u)
    assert m["max_deg"] == pytest.approx(3.0)
    assert m["mean_deg"] == pytest.approx(1.5)
    assert m["std_deg"] == pytest.approx(math.sqrt(1.25))  # (64): population deviation of |e1|
    assert m["max_abs_u"] == 1.0
    assert m["mean_abs_du"] == pytest.approx(1.0)
    assert m["chattering_v"] == pytest.approx(2.0)


def test_a_smooth_input_scores_a_small_chattering_index() -> None:
    t = np.arange(0.0, 20.0, 1e-3)
    u = 8.0 * np.sin(2.0 * np.pi * t)  # the fast trajectory's rate, 8 V
    assert tracking_metrics(np.zeros_like(t), u)["chattering_v"] < 1e-3


def test_start_and_after_split_at_the_start_span() -> None:
    time = np.arange(0.0, 2.0, 1e-3)
    e1 = np.where(time < 0.1, np.radians(0.05), np.radians(0.01))
    e1[1500] = -np.radians(0.02)
    start, after = start_and_after_max_deg(time, e1)
    assert (start, after) == (pytest.approx(0.05), pytest.approx(0.02))
    assert start_and_after_max_deg(time[:100], e1[:100]) == (pytest.approx(0.05), 0.0)
    assert start_and_after_max_deg(time, e1, start=0.0)[0] == 0.0
    assert START_S == 0.5
