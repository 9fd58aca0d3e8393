"""Helpers of the rostests (simulator_test.py, simulator_lockstep_test.py,
simulator_determinism_test.py, the planner_node tests, ...): polling a condition on wall time,
reading a counter out of a sim/status message, how many messages of a topic a node has
received, and a vehicle pose on a simulated clock."""
import time
import xmlrpc.client

import rosgraph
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


def messages_received(node, topic):
    """How many messages of `topic` the node `node` has read off its connections, as its own
    slave API reports them (getBusStats). roscpp reads every connection in one thread and
    queues a message's callback right after counting it, so a message published after this
    count went up reaches the node's callback queues after the one counted."""
    uri = rosgraph.Master(rospy.get_name()).lookupNode(node)
    reply = xmlrpc.client.ServerProxy(uri).getBusStats(rospy.get_name())
    # The slave API says [code, message, [publications, subscriptions, services]]; roscpp
    # answers [publications, subscriptions] (it fills the reply with the stats themselves).
    stats = reply[2] if len(reply) == 3 and reply[0] == 1 else reply
    total = 0
    for name, connections in stats[1]:  # subscriptions: [topic, [[id, bytes, messages, ...]]]
        if name == topic:
            total += sum(c[2] for c in connections)
    return total


def clock_and_pose(t_s, x, y, z, nan=False):
    """The /clock message for sim time t_s and the vehicle's pose then (world frame, level;
    with nan, x is NaN), as the planner_node tests send them."""
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    stamp = rospy.Time.from_sec(t_s)
    p = PoseStamped()
    p.header.stamp = stamp
    p.header.frame_id = "world"
    p.pose.position.x, p.pose.position.y, p.pose.position.z = x, y, z
    if nan:
        p.pose.position.x = float("nan")
    p.pose.orientation.w = 1.0
    return Clock(clock=stamp), p


class LockstepSim:
    """What a rostest of mav_simulator in lockstep listens to: every sim/status (statuses, under
    lock), the latest /clock (clock[0]), and a subscriber on the left image, since sim time
    starts in lockstep only once that has one."""

    def __init__(self):
        import threading
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Image
        from active_mvs.msg import MissionStatus
        self.lock = threading.Lock()
        self.statuses = []
        self.clock = [None]
        rospy.Subscriber("sim/status", MissionStatus, self._on_status, queue_size=1000)
        rospy.Subscriber("/clock", Clock, lambda m: self.clock.__setitem__(0, m.clock),
                         queue_size=10)
        rospy.Subscriber("stereo/left/image_raw", Image, lambda m: None, queue_size=1)

    def _on_status(self, msg):
        with self.lock:
            self.statuses.append(msg)

    def since(self, n):
        """The statuses from the n-th on."""
        with self.lock:
            return list(self.statuses[n:])
