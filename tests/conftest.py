"""The whole suite's order: the long tests first.

`make test` runs the suite on several workers (pytest-xdist, one test handed out at a time): a
long test started last would run alone at the end while the other workers idle, so the tests
marked ``slow`` (tens of seconds each) go to the front of the collection and start together.
Among themselves and among the rest the order stays the files' own.
"""

from __future__ import annotations


def pytest_collection_modifyitems(items):
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
