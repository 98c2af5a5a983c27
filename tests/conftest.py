"""Shared test configuration."""

import gc

from gesp_evo.experiment import problems


def pytest_sessionfinish(session, exitstatus):
    """Free cached simulators while their C libraries are still loaded (pymunk otherwise
    complains from finalizers at interpreter exit)."""
    problems._CACHE.clear()
    gc.collect()


def pytest_collection_modifyitems(config, items):
    """Long tests first (``slow``, and the groups that share a costly setup): pytest-xdist hands
    tests out in this order, so the long ones start early and the many short ones fill in at
    the end instead of one worker finishing a long test alone."""
    items.sort(key=lambda item: not (item.get_closest_marker("slow")
                                     or item.get_closest_marker("xdist_group")))
