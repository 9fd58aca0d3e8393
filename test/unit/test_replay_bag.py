#!/usr/bin/python3
"""Unit test of the replay's bag checks (scripts/replay_bag.py) and the replay supervisor's
pieces (scripts/replay_supervisor.py) without ROS (no roscore, no build): the topic table
(missing, empty, wrong type, another message definition), each keyframe (image, camera info,
pose), one camera over the keyframes and the stereo camera info, ids and gaps; bags that are
missing, left .active, empty, not bags, truncated, foreign (written here with rosbag's Python
API) and the committed test/data/replay_small.bag; the --depth-param overrides; the scene from
the mission's metrics.json; the end condition; the agreement with the mission's model; and
main()'s exit status 2 on a bad bag with nothing launched.

  /usr/bin/python3 test/unit/test_replay_bag.py      (make test runs it through rosunit)
"""
import contextlib
import copy
import io
import json
import os
import shutil
import sys
import tempfile
import types
import unittest
from unittest import mock

REPO = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path.insert(0, os.path.join(REPO, "scripts"))
import replay_bag as rb  # noqa: E402
import replay_supervisor as rs  # noqa: E402

SMALL_BAG = os.path.join(REPO, "test", "data", "replay_small.bag")
NS = types.SimpleNamespace


def camera_info(w=188, h=120, f=94.0):
    return NS(width=w, height=h, K=[f, 0, (w - 1) / 2.0, 0, f, (h - 1) / 2.0, 0, 0, 1])


def keyframe(kf_id=0, w=188, h=120, encoding="mono8", info=None, q=(0, 0, 0, 1)):
    image = NS(width=w, height=h, encoding=encoding, step=w * rb.BYTES_PER_PIXEL.get(encoding, 1),
               data=b"\0" * (w * h * rb.BYTES_PER_PIXEL.get(encoding, 1)))
    pose = NS(position=NS(x=0.0, y=-6.0, z=1.5),
              orientation=NS(x=q[0], y=q[1], z=q[2], w=q[3]))
    return NS(id=kf_id, image=image, camera_info=info or camera_info(w, h), pose=pose)


GOOD_TOPICS = {"/slam/keyframe": ("active_mvs/Keyframe", "k5", 60),
               "sim/status": ("active_mvs/MissionStatus", "s5", 10),
               "chatter": ("std_msgs/String", "x", 3)}  # not played: ignored


class TopicTableTest(unittest.TestCase):
    def test_good_table_has_no_problem(self):
        self.assertEqual(rb.check_topics(GOOD_TOPICS, {"active_mvs/Keyframe": "k5"}), [])

    def test_missing_keyframes_are_named_with_the_bags_topics(self):
        problems = rb.check_topics({"chatter": ("std_msgs/String", "x", 1)})
        self.assertEqual(len(problems), 1)
        self.assertIn("no slam/keyframe (active_mvs/Keyframe)", problems[0])
        self.assertIn("chatter", problems[0])

    def test_empty_keyframe_topic(self):
        problems = rb.check_topics({"slam/keyframe": ("active_mvs/Keyframe", "k5", 0)})
        self.assertEqual(problems, ["slam/keyframe holds no message"])

    def test_wrong_type_of_a_played_topic(self):
        topics = dict(GOOD_TOPICS, **{"ground_truth/odometry": ("geometry_msgs/PoseStamped",
                                                                "p", 5)})
        problems = rb.check_topics(topics)
        self.assertEqual(problems, ["ground_truth/odometry is of type geometry_msgs/PoseStamped, "
                                    "not nav_msgs/Odometry"])

    def test_another_message_definition(self):
        problems = rb.check_topics(GOOD_TOPICS, {"active_mvs/Keyframe": "other"})
        self.assertEqual(len(problems), 1)
        self.assertIn("slam/keyframe", problems[0])
        self.assertIn("md5 k5", problems[0])
        self.assertIn("another version", problems[0])


class KeyframeTest(unittest.TestCase):
    def test_good_keyframe(self):
        self.assertIsNone(rb.keyframe_problem(keyframe()))
        self.assertIsNone(rb.keyframe_problem(keyframe(encoding="rgb8")))

    def test_bad_keyframes(self):
        short = keyframe()
        short.image.data = short.image.data[:-1]
        cases = [
            (keyframe(encoding="32FC1"), "image encoding '32FC1'"),
            (keyframe(w=0), "empty image"),
            (short, "image data of 22559 bytes"),
            (keyframe(info=camera_info(376, 240)), "camera info is 376x240, the image 188x120"),
            (keyframe(info=camera_info(f=0.0)), "focal lengths"),
            (keyframe(info=NS(width=188, height=120, K=[1, 0, 500, 0, 1, 50, 0, 0, 1])),
             "principal point"),
            (keyframe(info=NS(width=188, height=120, K=[1.0] * 4)), "K has 4 values"),
            (keyframe(q=(0, 0, 0, 2)), "not a unit quaternion"),
            (keyframe(q=(0, 0, float("nan"), 1)), "not finite"),
        ]
        for kf, want in cases:
            why = rb.keyframe_problem(kf)
            self.assertIsNotNone(why, want)
            self.assertIn(want, why)

    def test_one_camera_ids_and_gaps(self):
        check = rb.KeyframeCheck(camera_info())
        for i in (0, 1, 2, 5, 6):
            check.add(keyframe(i))
        self.assertEqual(check.problems(), [])
        self.assertEqual((check.count, check.first_id, check.last_id, check.gaps), (5, 0, 6, 2))
        check.add(keyframe(6))  # repeated id
        other = keyframe(7, info=camera_info(f=90.0))
        check.add(other)  # another camera
        problems = check.problems()
        self.assertEqual(len(problems), 2)
        self.assertIn("keyframe 6: id 6 does not follow 6", problems[0])
        self.assertIn("keyframe 7: its camera", problems[1])
        self.assertIn("fx 90.00", problems[1])

    def test_stereo_camera_must_match(self):
        check = rb.KeyframeCheck(camera_info(376, 240, 188.0))
        check.add(keyframe(0))
        self.assertEqual(len(check.problems()), 1)
        self.assertIn("stereo/left/camera_info", check.problems()[0])

    def test_listed_problems_are_bounded(self):
        check = rb.KeyframeCheck(max_listed=2)
        for i in range(5):
            check.add(keyframe(i, encoding="yuv422"))
        self.assertEqual(len(check.problems()), 3)
        self.assertIn("3 more bad keyframes", check.problems()[-1])


def write_bag(path, entries):
    """entries: [(topic, message)] at times 1, 2, ... s."""
    import rosbag
    import rospy
    with rosbag.Bag(path, "w") as bag:
        for i, (topic, msg) in enumerate(entries):
            bag.write(topic, msg, rospy.Time(1 + i))


class BagFileTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="amvs_replay_bag_test_")
        self.addCleanup(shutil.rmtree, self.tmp)

    def path(self, name):
        return os.path.join(self.tmp, name)

    def assert_bag_error(self, path, *words):
        with self.assertRaises(rb.BagError) as ctx:
            rb.read_bag_contents(path)
        for w in words:
            self.assertIn(w, str(ctx.exception))
        return str(ctx.exception)

    def test_missing_bag(self):
        self.assert_bag_error(self.path("flight.bag"), "no bag", "flight.bag")

    def test_active_bag_is_hinted(self):
        open(self.path("flight.bag.active"), "wb").close()
        self.assert_bag_error(self.path("flight.bag"), "flight.bag.active", "rosbag reindex")

    def test_empty_directory_and_garbage(self):
        open(self.path("empty.bag"), "wb").close()
        self.assert_bag_error(self.path("empty.bag"), "empty (0 bytes)")
        self.assert_bag_error(self.tmp, "is not a file")
        with open(self.path("text.bag"), "w") as f:
            f.write("this is not a bag\n" * 100)
        self.assert_bag_error(self.path("text.bag"), "text.bag", "not a readable bag")

    def test_truncated_bags(self):
        with open(SMALL_BAG, "rb") as f:
            data = f.read()
        for fraction in (0.05, 0.5, 0.95):
            with open(self.path("cut.bag"), "wb") as f:
                f.write(data[:int(len(data) * fraction)])
            self.assert_bag_error(self.path("cut.bag"), "cut.bag")

    def test_committed_bag_is_replayable(self):
        s = rb.read_bag_contents(SMALL_BAG)
        self.assertEqual((s["keyframes"], s["first_keyframe_id"], s["last_keyframe_id"],
                          s["missing_keyframe_ids"]), (60, 0, 59, 0))
        self.assertTrue(s["camera"].startswith("188x120"))
        self.assertLess(s["size_mb"], 5.0)
        self.assertGreater(s["duration_s"], 20.0)
        path = rb.flown_path(SMALL_BAG)
        self.assertGreater(len(path), 10)
        self.assertAlmostEqual(path[0][2], -6.0, delta=0.5)  # the small scene's start
        self.assertIsNotNone(rb.last_statuses(SMALL_BAG)["sim"])

    def test_foreign_bags(self):
        from std_msgs.msg import String
        write_bag(self.path("chatter.bag"), [("chatter", String(data="hi"))])
        self.assert_bag_error(self.path("chatter.bag"), "no slam/keyframe", "chatter")
        write_bag(self.path("typed.bag"), [("slam/keyframe", String(data="hi"))])
        self.assert_bag_error(self.path("typed.bag"), "slam/keyframe is of type std_msgs/String")

    def bag_keyframes(self):
        import rosbag
        with rosbag.Bag(SMALL_BAG) as bag:
            return [m for _, m, _ in bag.read_messages(topics=["slam/keyframe"])][:4]

    def test_wrong_camera_in_one_keyframe(self):
        kfs = self.bag_keyframes()
        bad = copy.deepcopy(kfs[2])
        bad.camera_info.K = list(bad.camera_info.K)
        bad.camera_info.K[0] *= 2.0
        write_bag(self.path("camera.bag"), [("slam/keyframe", k) for k in kfs[:2] + [bad]])
        why = self.assert_bag_error(self.path("camera.bag"), "keyframe %d" % bad.id,
                                    "not the first keyframe's")
        self.assertIn("fx 188.00", why)

    def test_keyframe_image_of_another_size_than_its_camera(self):
        kfs = self.bag_keyframes()
        bad = copy.deepcopy(kfs[0])
        bad.camera_info.width = 376
        write_bag(self.path("size.bag"), [("slam/keyframe", bad)])
        self.assert_bag_error(self.path("size.bag"), "keyframe %d" % bad.id,
                              "camera info is 376x120, the image 188x120")


class DepthOverridesTest(unittest.TestCase):
    KNOWN = {"num_sources", "filter/min_zncc", "tv/enabled"}

    def test_values_are_typed(self):
        self.assertEqual(rb.depth_overrides(["num_sources=6", "filter/min_zncc=0.7",
                                             "tv/enabled=false"], self.KNOWN),
                         {"num_sources": 6, "filter/min_zncc": 0.7, "tv/enabled": False})
        self.assertEqual(rs.depth_params_arg({"filter/min_zncc": 0.7}),
                         "{filter/min_zncc: 0.7}")
        self.assertEqual(rs.depth_params_arg({}), "{}")

    def test_errors_name_the_item(self):
        for item, want in (("num_sources", "not KEY=VALUE"), ("=3", "not KEY=VALUE"),
                           ("min_zncc=0.7", "did you mean filter/min_zncc"),
                           ("nothing=1", "no parameter nothing"),
                           ("num_sources=[1, 2]", "must be a number")):
            with self.assertRaises(ValueError) as ctx:
                rb.depth_overrides([item], self.KNOWN)
            self.assertIn(want, str(ctx.exception))

    def test_known_keys_are_depth_yaml(self):
        keys = rs.depth_known_keys(REPO)
        self.assertIn("filter/theta_var_m2", keys)
        self.assertIn("num_sources", keys)
        self.assertNotIn("filter", keys)


class SupervisorTest(unittest.TestCase):
    def test_scene_from_the_mission(self):
        self.assertEqual(rs.resolve_scene("", {"scene": "small"}, REPO),
                         ("small", os.path.join(REPO, "scenes", "small.yaml"), False))
        self.assertEqual(rs.resolve_scene("church", {"scene": "small"}, REPO)[0], "church")
        path = os.path.join(REPO, "scenes", "small.yaml")
        self.assertEqual(rs.resolve_scene("", {"scene": "x", "scene_file": path}, REPO),
                         ("small", path, True))
        for arg, mission, want in (("", None, "give --scene"), ("nowhere", None, "no scene"),
                                   ("/no/such.yaml", None, "no scene file")):
            with self.assertRaises(ValueError) as ctx:
                rs.resolve_scene(arg, mission, REPO)
            self.assertIn(want, str(ctx.exception))

    def test_end_condition_priority(self):
        done, failed = NS(state="done", message=""), NS(state="failed", message="no keyframe")
        self.assertIsNone(rs.replay_end(None, None, None, 0.0, 10.0))
        self.assertIsNone(rs.replay_end(NS(state="playing", message=""), None, None, 0, 10))
        self.assertEqual(rs.replay_end(done, None, None, 11.0, 10.0), "timeout")
        self.assertEqual(rs.replay_end(done, None, "SIGINT", 0, 10), "interrupted by SIGINT")
        self.assertEqual(rs.replay_end(done, 1, None, 0, 10), "replay done")
        self.assertEqual(rs.replay_end(failed, 1, None, 0, 10), "replay failed: no keyframe")
        self.assertIn("roslaunch exited (1)", rs.replay_end(None, 1, None, 0, 10))

    def test_agreement(self):
        mission = {"model": {"accuracy_mean_m": 0.30, "completeness_15cm_pct": 9.0}}
        a = rs.agreement({"accuracy_mean_m": 0.31, "completeness_15cm_pct": 8.5}, 950,
                         mission, 1000)
        self.assertEqual(a["surfels"], {"mission": 1000, "replay": 950, "difference_pct": -5.0})
        self.assertAlmostEqual(a["completeness_15cm_pct"]["difference"], -0.5)
        self.assertAlmostEqual(a["accuracy_mean_m"]["difference"], 0.01)
        self.assertIsNone(rs.agreement({}, 1, None, 1))
        self.assertIsNone(rs.agreement(None, 1, mission, 1))

    def test_launch_arguments(self):
        args = rs.launch_arguments("b.bag", "/s.yaml", 0.02, {"num_sources": 6})
        self.assertIn("bag:=" + os.path.abspath("b.bag"), args)
        self.assertIn("theta_var_m2:=0.02", args)
        self.assertIn("depth_params:={num_sources: 6}", args)
        self.assertFalse(any(a.startswith("theta_var_m2") for a in
                             rs.launch_arguments("b.bag", "/s.yaml", None, {})))

    def test_replay_stops_where_the_mission_saved(self):
        self.assertEqual(rs.replay_until({"flush_after_keyframe_id": 301}, False), 301)
        self.assertIsNone(rs.replay_until({"flush_after_keyframe_id": 301}, True))  # --whole-bag
        self.assertIsNone(rs.replay_until({"flush_after_keyframe_id": None}, False))
        self.assertIsNone(rs.replay_until({"scene": "small"}, False))  # an older mission
        self.assertIsNone(rs.replay_until(None, False))
        self.assertIn("until_keyframe_id:=301",
                      rs.launch_arguments("b.bag", "/s.yaml", None, {}, 301))

    def test_bad_bag_exits_2_and_launches_nothing(self):
        with tempfile.TemporaryDirectory() as tmp:
            with open(os.path.join(tmp, "metrics.json"), "w") as f:
                json.dump({"scene": "small"}, f)
            with open(os.path.join(tmp, "flight.bag"), "wb") as f:
                f.write(b"#ROSBAG V2.0\n" + b"\0" * 100)
            for bag in (os.path.join(tmp, "flight.bag"), os.path.join(tmp, "none.bag")):
                out = io.StringIO()
                with mock.patch.object(rs, "start_launch",
                                       side_effect=AssertionError("launched")), \
                        contextlib.redirect_stdout(out):
                    self.assertEqual(rs.main([bag, "--scene", "small"]), 2)
                self.assertIn("Nothing was replayed", out.getvalue())
                self.assertIn(os.path.basename(bag), out.getvalue())
            # No results directory was made.
            self.assertEqual(sorted(os.listdir(tmp)), ["flight.bag", "metrics.json"])


if __name__ == "__main__":
    if any(a.startswith("--gtest_output=xml:") for a in sys.argv):
        import rosunit  # make test: JUnit XML for catkin_test_results
        rosunit.unitrun("active_mvs", "replay_bag", "__main__")
    else:
        unittest.main(verbosity=2)
