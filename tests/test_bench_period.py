"""The run.period rows' estimator (jointlab.bench.jobs.period_cost) on synthetic pairs of walls,
where the true cost of one more period is known: no process is timed here."""

from __future__ import annotations

import statistics

import pytest

from jointlab.bench.jobs import period_cost

PERIODS = 40_000.0
START_S = 2.3  # start-up of a run on a machine at speed 1 [s]


def _pair(speed: float, raw_us: float, steps_per_period: float, *, startup_extra_s: float = 0.0) -> tuple:
    """(long wall, short wall, raw step) of a pair on a machine ``speed`` times slower than at 1:
    start-up and every period scale with it; one period costs ``steps_per_period`` raw steps."""
    raw = raw_us * speed
    per_s = steps_per_period * raw * 1e-6
    return (START_S * speed + (PERIODS + 500) * per_s, START_S * speed + 500 * per_s + startup_extra_s, raw)


def test_a_machine_whose_speed_drifts_between_pairs_gives_the_true_cost() -> None:
    speeds = (1.0, 2.0, 1.0, 1.7, 1.2)  # a shared host drifts by 2x within minutes
    pairs = [_pair(s, 2.7, 5.0) for s in speeds]
    cost = period_cost(pairs, PERIODS)
    assert cost["value"] == pytest.approx(4.0, rel=1e-9)  # five raw steps a period: four beyond the plant's one
    assert cost["total_raw_steps"] == pytest.approx(5.0, rel=1e-9)
    assert cost["spread"] == pytest.approx([4.0, 4.0], rel=1e-9)
    assert cost["resolved"]
    # the scenario is one where pairing matters: the fastest walls of each kind, over the median raw step, are off
    fastest = (min(p[0] for p in pairs) - min(p[1] for p in pairs)) / PERIODS * 1e6
    raw = statistics.median(p[2] for p in pairs)
    assert abs((fastest - raw) / raw - 4.0) > 0.5


def test_one_pair_with_a_start_up_hiccup_does_not_move_the_median() -> None:
    pairs = [_pair(s, 2.7, 5.0) for s in (1.0, 1.3, 1.1, 1.0, 1.2)]
    pairs[2] = _pair(1.1, 2.7, 5.0, startup_extra_s=0.6)  # the short run of one pair 0.6 s late
    cost = period_cost(pairs, PERIODS)
    assert cost["value"] == pytest.approx(4.0, rel=1e-9)
    assert cost["spread"][0] < 0  # that pair alone reads a negative cost
    assert cost["spread"][1] == pytest.approx(4.0, rel=1e-9)


def test_walls_that_do_not_grow_with_the_run_are_unresolved() -> None:
    pairs = [(2.5, 2.5, 2.7), (2.6, 2.55, 2.8), (2.4, 2.45, 2.6)]
    assert not period_cost(pairs, PERIODS)["resolved"]


def test_the_floor_spreads_the_outputs_over_the_cores_and_keeps_the_loop_in_series() -> None:
    from jointlab.bench.jobs import period_floor

    # a loop of 3 raw steps and outputs of 4 raw steps of CPU: on 2 cores at best 3 + 2 steps a period
    assert period_floor(7.5, 10.0, 2.5, 2) == pytest.approx(4.0, rel=1e-12)
    assert period_floor(7.5, 10.0, 2.5, 1) == pytest.approx(6.0, rel=1e-12)  # one core: all in series
    # more cores never lower the floor below the serial loop's own cost
    assert period_floor(7.5, 10.0, 2.5, 10_000) > (7.5 - 2.5) / 2.5
    with pytest.raises(ValueError, match="cores"):
        period_floor(7.5, 10.0, 2.5, 0)
