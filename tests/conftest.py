"""Shared test configuration."""

import gc

from gesp_evo.experiment import problems


def pytest_sessionfinish(session, exitstatus):
    """Free cached simulators while their C libraries are still loaded (pymunk otherwise
    complains from finalizers at interpreter exit)."""
    problems._CACHE.clear()
    gc.collect()
