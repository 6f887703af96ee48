import os
import sys

# tests/reference.py is imported as a plain module by several test files
sys.path.insert(0, os.path.dirname(__file__))

import time  # noqa: E402

import pytest  # noqa: E402

#: A time budget for the test run (.ci/run sets it for the slow tests): the Unix time
#: after which no further test starts. The tests not started are reported as skipped;
#: the one running finishes, so that every reported result is whole and pytest prints
#: its summary (a signal at the budget's end could cut it off and lose a failure).
DEADLINE = float(os.environ.get("TRACOPT_TEST_DEADLINE", "inf") or "inf")


def pytest_runtest_setup(item):
    if time.time() > DEADLINE:
        pytest.skip("the time budget of this test run (TRACOPT_TEST_DEADLINE) is used up")
