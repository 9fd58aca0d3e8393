#!/usr/bin/env python3
"""scripts/bench render: stereo pair + left depth of the church at 752x480.

Driver for the C++ program bench_render (declared in src/sim/render.cmake; scripts/bench
builds the workspace before running this). Its last line is
`render: stereo_hz=... triangles=... view_ms=...`.
"""
import os
import subprocess
import sys

exe = os.path.join(os.environ.get("AMVS_WS", ".ws"), "devel", "lib", "active_mvs", "bench_render")
sys.exit(subprocess.call([exe] + sys.argv[1:]))
