"""Made test/data/replay_small.bag from a recorded flight (rosbag's Python API, no roscore):
the first SECONDS of sim time, with what a replay plays for the reconstruction: every
keyframe, the statuses and commands, the camera info and the ground truth at a tenth of their
rate (the path needs no more), no tf; lz4.

  /usr/bin/python3 test/data/trim_bag.py results/<small quick mission>/flight.bag \
      test/data/replay_small.bag 30
"""
import sys

import rosbag

# topic -> keep every N-th message
KEEP = {"slam/keyframe": 1, "slam/keyframe_poses": 1, "planner/view_targets": 1,
        "sim/status": 1, "planner/status": 1, "stereo/left/camera_info": 10,
        "ground_truth/odometry": 10, "command/trajectory": 1}


def trim(src, dst, seconds):
    seen = {}
    with rosbag.Bag(src) as bag, rosbag.Bag(dst, "w", compression="lz4") as out:
        t0 = bag.get_start_time()
        names = list(KEEP) + ["/" + k for k in KEEP]  # recorded relative: no slash
        for topic, msg, t in bag.read_messages(topics=names, raw=True):
            if t.to_sec() - t0 > seconds:
                break
            name = topic.lstrip("/")
            seen[name] = seen.get(name, 0) + 1
            if (seen[name] - 1) % KEEP[name] == 0:
                out.write(name, msg, t, raw=True)


if __name__ == "__main__":
    trim(sys.argv[1], sys.argv[2], float(sys.argv[3]))
