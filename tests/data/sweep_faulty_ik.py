"""IK replacements for Lab 1 that fail in each way a sweep must survive (tests/test_sweep.py).

Each is a factory that fails when the lab calls it, before anything is simulated, so that the
cases end within the child's start-up time.
"""

import os
import time


def Raises():
    """Raises an exception: the lab exits with status 4 (role_failed)."""
    raise RuntimeError("this IK always fails")


def Hangs():
    """Never returns: the sweep's time limit kills the case (timeout)."""
    while True:
        time.sleep(1)


def Aborts():
    """Aborts the process, as a crash in C++ code would (crashed, SIGABRT)."""
    os.abort()


def EatsMemory():
    """Asks for 64 GB at once, more than any case's memory limit (memory)."""
    return bytearray(64 << 30)
