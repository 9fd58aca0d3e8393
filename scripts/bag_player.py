#!/usr/bin/python3
"""bag_player: plays a recorded flight (flight.bag of `scripts/mission --record`) into the
reconstruction nodes on the bag's clock, as fast as they allow and without dropping a
keyframe (launch/replay.launch starts it beside depth_node, surfel_node and volumetric_node).

  - Checks the bag first (scripts/replay_bag.py): a missing, truncated or foreign bag (no
    slam/keyframe, another type or message definition, a bad camera) stops the node with the
    reason (exit status 2); replay/status says "failed" and why.
  - Waits (wall clock, ~connect_timeout_s) until depth_node takes slam/keyframe and the nodes
    downstream are connected (~wait_for: "node:topic:N" publishers that must have N
    subscribers connected, from the node's own bus info), so that nothing is lost at the start.
  - Publishes the recorded topics in the bag's order, /clock from each message's recorded time
    (the recorder's clock: the simulator's sim time), and after each keyframe waits for its
    depth/ack (what the simulator's lockstep gate waits for), so that depth_node never has
    more than one keyframe queued. Before a keyframe it also waits until volumetric_node is
    at most ~max_maps_ahead depth maps behind depth_node (volumetric/ack, one per depth map),
    so that no depth map falls off a subscriber queue (10 deep).
  - At the end (~flush_at_end) calls depth/flush for the references still waiting for later
    keyframes, waits for volumetric_node to take those maps, and publishes replay/status
    "done" (latched), then stays up until the launch ends (the supervisor saves the model).

Parameters: ~bag (path), ~ack_timeout_s (300: one keyframe, wall), ~connect_timeout_s (120),
~max_maps_ahead (4), ~wait_for, ~flush_at_end (true), ~status_every (10 keyframes),
~until_keyframe_id (-1: the whole bag; else the last keyframe played: the one the mission's
depth_node had taken when the mission saved its model, metrics.json's flush_after_keyframe_id).
"""
import os
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import replay_bag as rb  # noqa: E402


class Counters:
    """Acknowledged keyframe ids (depth/ack), depth maps seen and volumetric acks, under one
    condition variable that the waits use."""

    def __init__(self):
        self.cond = threading.Condition()
        self.acked = set()
        self.depth_maps = 0
        self.volumetric_acks = 0

    def on_ack(self, msg):
        with self.cond:
            self.acked.add(msg.data)
            self.cond.notify_all()

    def on_depth_map(self, _msg):
        with self.cond:
            self.depth_maps += 1
            self.cond.notify_all()

    def on_volumetric_ack(self, _msg):
        with self.cond:
            self.volumetric_acks += 1
            self.cond.notify_all()

    def wait(self, predicate, timeout_s, alive):
        """Waits (wall clock) until predicate() holds under the lock; False on timeout or when
        alive() turns false (ROS shutting down)."""
        deadline = time.time() + timeout_s
        with self.cond:
            while not predicate():
                left = deadline - time.time()
                if left <= 0 or not alive():
                    return False
                self.cond.wait(min(left, 0.5))
            return True


def out_connections(master, node, topic, caller):
    """How many subscribers node's publisher of topic has connected (its getBusInfo)."""
    import xmlrpc.client
    uri = master.lookupNode(node)
    code, _, info = xmlrpc.client.ServerProxy(uri).getBusInfo(caller)
    if code != 1:
        return 0
    return sum(1 for c in info if len(c) > 4 and c[2] == "o" and c[4] == topic and
               (len(c) < 6 or c[5]))


def parse_wait_for(text):
    """"node:topic:N ..." -> [(/node, /topic, N)]."""
    out = []
    for item in text.split():
        node, topic, n = item.rsplit(":", 2)
        out.append(("/" + node.lstrip("/"), "/" + topic.lstrip("/"), int(n)))
    return out


class Player:
    def __init__(self):
        import rospy
        from active_mvs.msg import MissionStatus
        self.rospy = rospy
        raw = str(rospy.get_param("~bag", ""))
        self.bag_path = os.path.abspath(os.path.expanduser(raw)) if raw else ""
        self.ack_timeout_s = float(rospy.get_param("~ack_timeout_s", 300.0))
        self.connect_timeout_s = float(rospy.get_param("~connect_timeout_s", 120.0))
        self.max_maps_ahead = int(rospy.get_param("~max_maps_ahead", 4))
        self.wait_for = parse_wait_for(rospy.get_param(
            "~wait_for", "depth_node:depth/depth_map:3 surfel_node:surfel/surfels:1"))
        self.flush_at_end = bool(rospy.get_param("~flush_at_end", True))
        self.status_every = max(1, int(rospy.get_param("~status_every", 10)))
        # The last keyframe played (the mission's flush_after_keyframe_id); < 0: the whole bag.
        self.until_id = int(rospy.get_param("~until_keyframe_id", -1))
        self.MissionStatus = MissionStatus
        self.status_pub = rospy.Publisher("replay/status", MissionStatus, queue_size=1,
                                          latch=True)
        self.counters = Counters()
        self.played_keyframes = 0
        self.messages = 0
        self.sim_s = 0.0

    def status(self, state, message):
        s = self.MissionStatus()
        s.header.stamp = self.rospy.Time.now()
        s.state = state
        s.keyframes = self.played_keyframes
        s.flight_time_s = self.sim_s
        s.message = message
        self.status_pub.publish(s)

    def fail(self, why):
        self.rospy.logfatal("bag_player: " + why)
        self.status(self.MissionStatus.STATE_FAILED, why)
        time.sleep(0.5)  # for the latched status to reach a waiting supervisor
        return 2

    def alive(self):
        return not self.rospy.is_shutdown()

    def wait_connected(self, pubs, clock_pub, subs):
        """Waits until depth_node subscribes to the keyframes, our subscribers are connected
        and each ~wait_for publisher has its subscribers; returns None or what is missing."""
        import rosgraph
        master = rosgraph.Master(self.rospy.get_name())
        deadline = time.time() + self.connect_timeout_s
        while self.alive():
            missing = []
            if pubs[rb.KEYFRAME_TOPIC].get_num_connections() < 1:
                missing.append("no subscriber of slam/keyframe (depth_node)")
            if clock_pub.get_num_connections() < 1:
                missing.append("no subscriber of /clock")
            for name, sub in subs.items():
                if sub.get_num_connections() < 1:
                    missing.append("no publisher of %s connected" % name)
            for node, topic, n in self.wait_for:
                try:
                    have = out_connections(master, node, topic, self.rospy.get_name())
                except Exception:
                    have = -1
                if have < n:
                    missing.append("%s: %s has %s of %d subscribers" % (
                        node, topic, "no bus info" if have < 0 else have, n))
            if not missing:
                return None
            if time.time() > deadline:
                return "; ".join(missing)
            time.sleep(0.2)
        return "shut down while waiting for the nodes"

    def run(self):
        rospy = self.rospy
        import roslib.message
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import UInt32
        if not self.bag_path:
            return self.fail("no ~bag parameter (replay.launch bag:=/path/flight.bag)")
        try:
            summary = rb.read_bag_contents(self.bag_path, rb.message_md5sums)
        except rb.BagError as e:
            return self.fail(str(e))
        rospy.loginfo("bag_player: %s: %d keyframes (ids %d-%d, %d missing), %s, %.1f s of "
                      "sim time" % (self.bag_path, summary["keyframes"],
                                    summary["first_keyframe_id"], summary["last_keyframe_id"],
                                    summary["missing_keyframe_ids"], summary["camera"],
                                    summary["duration_s"]))
        classes, pubs = {}, {}
        for topic in summary["topics"]:
            if topic not in rb.PLAYED_TOPICS:
                continue
            classes[topic] = roslib.message.get_message_class(rb.PLAYED_TOPICS[topic])
            # Keyframes wait for their ack: never more than one in the queue. The rest may
            # come in bursts (100 Hz ground truth between two keyframes).
            pubs[topic] = rospy.Publisher("/" + topic, classes[topic],
                                          queue_size=10 if topic == rb.KEYFRAME_TOPIC else 2000,
                                          latch=topic == "tf_static")
        clock_pub = rospy.Publisher("/clock", Clock, queue_size=100)
        subs = {"depth/ack": rospy.Subscriber("/depth/ack", UInt32, self.counters.on_ack,
                                              queue_size=100),
                "volumetric/ack": rospy.Subscriber("/volumetric/ack", UInt32,
                                                   self.counters.on_volumetric_ack,
                                                   queue_size=100)}
        depth_sub = rospy.Subscriber("/depth/depth_map", rospy.AnyMsg,
                                     self.counters.on_depth_map, queue_size=100)
        self.status("waiting", "waiting for the nodes")
        why = self.wait_connected(pubs, clock_pub, subs)
        if why is not None:
            return self.fail("the pipeline did not come up within %.0f s: %s" % (
                self.connect_timeout_s, why))
        if depth_sub.get_num_connections() < 1:
            rospy.logwarn("bag_player: depth/depth_map not connected: volumetric_node's lag "
                          "is not bounded")
        why = self.play(classes, pubs, clock_pub, summary)
        if why is not None:
            return self.fail(why)
        return None

    def play(self, classes, pubs, clock_pub, summary):
        import rosbag
        from rosgraph_msgs.msg import Clock
        rospy = self.rospy
        c = self.counters
        wall0 = time.time()
        t0 = None
        last_t = None
        names = ["/" + t for t in pubs] + list(pubs)
        self.status("playing", "playing %s" % self.bag_path)
        with rosbag.Bag(self.bag_path) as bag:
            for topic, raw, t in bag.read_messages(topics=names, raw=True):
                if not self.alive():
                    return "shut down while playing"
                name = rb.topic_name(topic)
                msg = classes[name]()
                msg.deserialize(raw[1])
                if name == rb.KEYFRAME_TOPIC and 0 <= self.until_id < msg.id:
                    rospy.loginfo("bag_player: stopped after keyframe %d (~until_keyframe_id), "
                                  "%d keyframes played" % (self.until_id, self.played_keyframes))
                    break
                if t0 is None:
                    t0 = t
                if last_t is None or t > last_t:
                    clock_pub.publish(Clock(clock=t))
                    last_t = t
                self.sim_s = (t - t0).to_sec()
                if name != rb.KEYFRAME_TOPIC:
                    pubs[name].publish(msg)
                    self.messages += 1
                    continue
                ahead = self.max_maps_ahead
                if not c.wait(lambda: c.depth_maps - c.volumetric_acks <= ahead,
                              self.ack_timeout_s, self.alive):
                    return ("volumetric_node took no depth map for %.0f s (%d depth maps, %d "
                            "taken) before keyframe %d" % (self.ack_timeout_s, c.depth_maps,
                                                           c.volumetric_acks, msg.id))
                pubs[name].publish(msg)
                self.messages += 1
                kf_id = msg.id
                if not c.wait(lambda: kf_id in c.acked, self.ack_timeout_s, self.alive):
                    return ("depth_node did not acknowledge keyframe %d on depth/ack within "
                            "%.0f s" % (kf_id, self.ack_timeout_s))
                self.played_keyframes += 1
                if self.played_keyframes % self.status_every == 0:
                    self.status("playing", "keyframe %d of %d, %.0f s wall" % (
                        self.played_keyframes, summary["keyframes"], time.time() - wall0))
        if self.flush_at_end:
            flushed = self.flush()
            if flushed is not None:
                rospy.logwarn("bag_player: " + flushed)
            time.sleep(1.0)  # for the flushed maps to reach volumetric_node and us
        if not c.wait(lambda: c.depth_maps <= c.volumetric_acks, self.ack_timeout_s,
                      self.alive):
            rospy.logwarn("bag_player: volumetric_node has taken %d of %d depth maps" % (
                c.volumetric_acks, c.depth_maps))
        message = ("played %d keyframes, %d messages, %.1f s of sim time in %.1f s wall; %d "
                   "depth maps" % (self.played_keyframes, self.messages, self.sim_s,
                                   time.time() - wall0, c.depth_maps))
        rospy.loginfo("bag_player: " + message)
        self.status(self.MissionStatus.STATE_DONE, message)
        return None

    def flush(self):
        """depth/flush (std_srvs/Trigger); None or why it failed."""
        from std_srvs.srv import Trigger
        try:
            self.rospy.wait_for_service("depth/flush", timeout=30.0)
            resp = self.rospy.ServiceProxy("depth/flush", Trigger)()
            self.rospy.loginfo("bag_player: depth/flush: %s" % resp.message)
            return None if resp.success else "depth/flush: " + resp.message
        except Exception as e:
            return "depth/flush failed: %s" % e


def main():
    import rospy
    rospy.init_node("bag_player")
    player = Player()
    rc = player.run()
    if rc is not None:
        sys.exit(rc)
    rospy.spin()


if __name__ == "__main__":
    main()
