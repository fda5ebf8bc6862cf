"""The flight loop runs no full garbage collection: its pauses were 0.26-1.0 s on a loaded machine."""

import gc

import pytest

from spgc_drone.companion.collector import LOCKSTEP_YOUNG, young_collections_only


@pytest.fixture(autouse=True)
def eager_collector():
    # Low thresholds make a small workload reach a full collection; the policy must hold at any threshold.
    before = gc.get_threshold()
    gc.set_threshold(100, 2, 2)
    yield
    gc.set_threshold(*before)


def _long_lived_containers(n: int) -> list:
    # Each list survives, so the young generations promote them and a full collection eventually falls due.
    return [[i] for i in range(n)]


def _collections_by_generation(work) -> dict[int, int]:
    seen = {0: 0, 1: 0, 2: 0}

    def count(phase, info):
        if phase == "start":
            seen[info["generation"]] += 1

    gc.callbacks.append(count)
    try:
        work()
    finally:
        gc.callbacks.remove(count)
    return seen


def test_default_collector_runs_full_collections_on_this_workload():
    # CPython defers a full collection until the new long-lived objects reach a quarter of those the last full
    # collection kept, so the test's own heap (pytest's, or an xdist worker's) is frozen first, as the policy
    # freezes the flight's, and one full collection then counts nothing as long-lived.
    kept = []
    gc.freeze()
    gc.collect()
    try:
        seen = _collections_by_generation(lambda: kept.extend(_long_lived_containers(20_000)))
    finally:
        gc.unfreeze()
    assert seen[2] >= 1, seen  # the workload is one that triggers full collections without the policy


def test_in_the_block_only_young_generations_are_collected():
    kept = []

    def flight():
        with young_collections_only():
            kept.extend(_long_lived_containers(20_000))
            inside.update(_collections_by_generation(lambda: kept.extend(_long_lived_containers(20_000))))

    inside: dict[int, int] = {}
    flight()
    assert inside[2] == 0, inside
    assert inside[0] > 0, inside  # young collections still run: cyclic garbage of the loop is still freed


def test_the_block_restores_the_thresholds_and_unfreezes():
    before = gc.get_threshold()
    with young_collections_only():
        assert gc.get_threshold()[:2] == before[:2]
        assert gc.get_threshold()[2] > 10**9
        assert gc.get_freeze_count() > 0
    assert gc.get_threshold() == before
    assert gc.get_freeze_count() == 0
    with young_collections_only(LOCKSTEP_YOUNG):
        assert gc.get_threshold()[0] == LOCKSTEP_YOUNG and gc.get_threshold()[1] == before[1]
        assert gc.get_threshold()[2] > 10**9
    assert gc.get_threshold() == before


def test_a_young_threshold_makes_fewer_young_collections_of_the_same_work():
    def steps():  # containers that live a while, as a batch of the log's calls does, then die together
        for _ in range(50):
            batch = [[i] for i in range(2_000)]
            del batch

    with young_collections_only():
        default = _collections_by_generation(steps)
    with young_collections_only(LOCKSTEP_YOUNG):
        lockstep = _collections_by_generation(steps)
    assert lockstep[2] == default[2] == 0
    assert default[0] > 100 and lockstep[0] <= default[0] / 10, (lockstep, default)


def test_cycles_made_in_the_block_are_freed_when_it_ends():
    class Node:
        pass

    def cycle():
        a, b = Node(), Node()
        a.other, b.other = b, a

    with young_collections_only():
        for _ in range(1000):
            cycle()
    assert not any(type(o) is Node for o in gc.get_objects())
