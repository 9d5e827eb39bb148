"""A pool of four searchers serving eight parents at once: every plan completes, and every
lockstep plan equals the in-process run of the same request (real router, real searcher
processes, parents in threads with their own bus sessions)."""

from __future__ import annotations

import threading

import numpy as np

from ma2k_bus.bus import BusOptions, Presence, open_session
from ma2k_bus.parent.run import DistributedOptions, Spawned, plan_distributed
from ma2k_bus.planner import plan_bidirectional
from ma2k_bus.proto import keys
from ma2k_bus.world import load_scenario


def test_four_searchers_serve_eight_parents_at_once_with_the_solo_results() -> None:
    sc = load_scenario("one-wall")
    reference = plan_bidirectional(sc, meeting="first")
    spawned = Spawned("pool8", searchers=4)
    try:
        # all four up before the parents start: with two of them still starting, the first
        # two could serve all eight plans one after the other and the pool would not be tried
        session = open_session(BusOptions(connect=(spawned.endpoint,)))
        presence = Presence(session, keys.searchers("pool8"))
        try:
            assert presence.wait(lambda alive: len(alive) == 4, timeout=60), presence.alive()
        finally:
            presence.close()
            session.close()
        # the eight ask at once: each, the first time it has found two idle searchers, waits
        # for the others to have found theirs (each parent opens its own session, and with
        # sessions opening one after another a pair could finish every plan before the next
        # parent looked, and serve all eight)
        together = threading.Barrier(8, timeout=60)
        asked = threading.local()

        def notify(line: str) -> None:
            if line.startswith("planning on searchers") and not getattr(asked, "once", False):
                asked.once = True
                together.wait()
        dist = DistributedOptions(prefix="pool8", meeting="first", bus=BusOptions(connect=(spawned.endpoint,)),
                                  find_timeout_s=60.0, timeout_s=120.0, notify=notify)
        results: list = [None] * 8
        errors: list[BaseException] = []

        def parent(i: int) -> None:
            try:
                results[i] = plan_distributed(sc, distributed=dist)
            except BaseException as exc:  # reported below, with the others
                errors.append(exc)
        threads = [threading.Thread(target=parent, args=(i,)) for i in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=180)
        assert not errors, errors
        assert all(r is not None for r in results), "a parent did not finish"
        for r in results:
            assert r.solved, r.reason
            assert r.extra.get("fallback") is None, "planned in-process, not by the pool"
            np.testing.assert_array_equal(r.micro_steps, reference.micro_steps)
            assert (r.extra["nodes_x"], r.extra["nodes_y"]) == (reference.extra["nodes_x"],
                                                                 reference.extra["nodes_y"])
        served = {sid for r in results for a in r.extra["attempts"] for sid in a["searchers"]}
        assert len(served) > 2, served  # more than one pair did the work
    finally:
        spawned.close()
