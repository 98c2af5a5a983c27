"""2D worlds in two threads: nothing aborts and every evaluation equals the serial one.

The worlds add their Chipmunk objects past pymunk's registry, so before a world let go of its
space it has to empty it itself (``BuiltBody.take_out_of``); without that, one thread's garbage
collection freed a dropped space while the other thread freed that space's creature, and
Chipmunk aborted the process (a constraint "removed twice"): this test failed 5 runs of 5 so.
The workload runs in a subprocess, since an abort would end the test process.
"""

from __future__ import annotations

import json
import subprocess
import sys

_WORKLOAD = r"""
import gc, json, sys, threading
import numpy as np
from gesp_evo.environments.modular2d import Modular2DEnv, random_body

gc.set_threshold(50, 2, 2)  # collections every few allocations: the two threads meet often
ROUNDS, FRAMES = int(sys.argv[1]), 20

def body(k):  # made in the evaluating thread: allocations there, so collections there too
    rng = np.random.default_rng(k)
    return random_body(rng, n_modules=int(rng.integers(1, 31)))

def evaluate(env, k):  # frame by frame: Python between Chipmunk calls, as a policy has
    env.reset(options={"body": body(k)})
    xs = []
    for _ in range(FRAMES):
        _, _, terminated, truncated, info = env.step(None)
        xs.append(info["objective"])
        if terminated or truncated:
            break
    return [len(xs), xs]

def run(out, rounds):
    env = Modular2DEnv(t_max=FRAMES)
    for _ in range(rounds):
        out.append([evaluate(env, k) for k in range(40)])
    env.close()

serial = []
run(serial, 1)
threaded = [[], []]
threads = [threading.Thread(target=run, args=(o, ROUNDS)) for o in threaded]
for t in threads:
    t.start()
for t in threads:
    t.join()
print(json.dumps({"serial": serial[0], "threaded": [r for o in threaded for r in o]}))
"""


def test_worlds_in_two_threads_neither_abort_nor_differ_from_serial():
    done = subprocess.run([sys.executable, "-X", "faulthandler", "-c", _WORKLOAD, "15"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    got = json.loads(done.stdout)
    assert len(got["threaded"]) == 30
    for round_ in got["threaded"]:
        assert round_ == got["serial"]
    assert any(steps == 20 for steps, _ in got["serial"])  # the evaluations really ran
