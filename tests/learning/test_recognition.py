"""Recognition of the sim's gestures: FSNN + SOM, with the $P recognizer as the baseline."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from bench.bench_recognition import dollar_run, som_run  # noqa: E402


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("start_phase", [False, True])
def test_repetitions_share_a_node_and_gestures_do_not(seed, start_phase):
    r = som_run(seed, start_phase, epochs=20)
    print(f"SOM seed {seed} start_phase {start_phase}: {r}")
    assert r["share"] >= 0.95
    assert r["distinct"], "two gestures share a SOM node"
    assert r["held_out_share"] >= 0.95 and r["held_out_distinct"]


def test_dollar_p_baseline_is_reported_and_cannot_tell_direction():
    r = dollar_run(0, False)
    print(f"$P accuracy {r['accuracy']:.3f}, per class {r['per_class']}")
    # A point cloud has no order: shapes are found, but cw and ccw circles are confused.
    assert r["per_class"]["square"] == 1.0 and r["per_class"]["up_down"] == 1.0
    assert min(r["per_class"]["circle_cw"], r["per_class"]["circle_ccw"]) < 0.9
