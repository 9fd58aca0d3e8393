"""Helpers of the simulator's rostests (simulator_test.py, simulator_lockstep_test.py):
polling a condition on wall time, and reading a counter out of a sim/status message."""
import time

import rospy


def wait_for(predicate, timeout_s, step_s=0.02):
    """True once predicate() holds, polled every step_s, within timeout_s of wall time."""
    deadline = time.time() + timeout_s
    while time.time() < deadline and not rospy.is_shutdown():
        if predicate():
            return True
        time.sleep(step_s)
    return predicate()


def counter(message, name):
    """The integer `name=N` of a sim/status message."""
    for field in message.split():
        if field.startswith(name + "="):
            return int(field[len(name) + 1:])
    raise AssertionError("no %s in %r" % (name, message))
