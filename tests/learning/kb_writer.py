"""Helper process for the SIGKILL test: writes trials to a knowledge base until killed.

Usage: python kb_writer.py DATA_DIR COMMITS [explicit|record|hold]. After each commit prints
``committed <id>``; then it starts the next trial, writes part of it, prints ``mid <n>`` and
blocks on stdin, so the parent can kill it half-way: ``explicit`` inside a transaction of its
own, ``record`` inside ``record_trial`` itself (after the maps and the node are written, as
the history row is about to be). ``hold`` opens the base as the motion process does (holding the
data directory's lock, failed writes reported, not raised), prints ``holding``, and records one
more trial for each line on stdin (``committed <id>``, or ``lost <count>`` when its write failed)
until stdin ends.
"""
import sys

import numpy as np

from motion_cpu.learning.knowledge_base import KnowledgeBase


def trial_values(n: int) -> dict:
    """The deterministic content of trial ``n`` (the test recomputes it to compare)."""
    rng = np.random.default_rng(n)
    return dict(node=n % 10, is_new=n < 10, arm="right", trajectory_rad=rng.uniform(-1, 1, (10, 4)),
                fitness=1.0 / (n + 1), fitness_history=np.array([[200.0, 2.0], [5000.0, 1.0 / (n + 1)]]),
                som_weights=rng.standard_normal((10, 325)), som_hits=np.arange(10) + n,
                fsnn_weights=rng.uniform(0, 1, (25, 25)))


def hold(data_dir: str, commits: int) -> None:
    """Hold the knowledge base open the way motion_cpu/main.py does, writing a trial per stdin line."""
    with KnowledgeBase(data_dir, lock=True, on_write_failed=lambda line: print(f"failed {line}", flush=True)) as kb:
        for n in range(commits):
            print(f"committed {kb.record_trial(**trial_values(n))}", flush=True)
        print("holding", flush=True)
        n = commits
        while sys.stdin.readline():
            trial_id = kb.record_trial(**trial_values(n))
            print(f"committed {trial_id}" if trial_id else f"lost {kb.lost_trials}", flush=True)
            n += 1


def main() -> None:
    commits = int(sys.argv[2])
    if len(sys.argv) > 3 and sys.argv[3] == "hold":
        hold(sys.argv[1], commits)
        return
    with KnowledgeBase(sys.argv[1]) as kb:
        for n in range(commits):
            trial_id = kb.record_trial(**trial_values(n))
            print(f"committed {trial_id}", flush=True)
        v = trial_values(commits)
        if len(sys.argv) > 3 and sys.argv[3] == "record":
            def stall(*args, **kwargs):
                print(f"mid {commits}", flush=True)
                sys.stdin.readline()  # the parent kills us here, inside record_trial
            kb.add_trial = stall
            kb.record_trial(**v)
            return
        with kb.transaction():
            kb.put_array("som_weights", v["som_weights"])
            kb.put_node(v["node"], v["arm"], v["trajectory_rad"], -1.0)
            kb.add_trial(v["node"], v["is_new"], v["arm"], v["fitness"], v["fitness_history"])
            print(f"mid {commits}", flush=True)
            sys.stdin.readline()  # the parent kills us here


if __name__ == "__main__":
    main()
