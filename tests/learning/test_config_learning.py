"""The learning config sections reject bad values with one clear line."""
import pytest

from common.config.learning import FsnnConfig, SegmentationConfig, SomConfig, Ssga2Config
from common.errors import ConfigError


@pytest.mark.parametrize("cls, kwargs, key", [
    (FsnnConfig, {"gamma_syn": 1.0}, "gamma_syn"),
    (FsnnConfig, {"sigma_px": 0.0}, "sigma_px"),
    (FsnnConfig, {"threshold": 1.5}, "threshold"),
    (FsnnConfig, {"resample_points": 3}, "resample_points"),
    (FsnnConfig, {"smooth_frames": 0}, "smooth_frames"),
    (FsnnConfig, {"views_per_axis": 0}, "views_per_axis"),
    (FsnnConfig, {"view_span_cells": 0.8}, "view_span_cells"),
    (SomConfig, {"nodes": 0}, "nodes"),
    (SomConfig, {"nodes": 2.5}, "nodes"),
    (SomConfig, {"knowledge_file": "../x.db"}, "knowledge_file"),
    (SomConfig, {"knowledge_import_max_mb": 0}, "knowledge_import_max_mb"),
    (SomConfig, {"knowledge_import_max_mb": "64"}, "knowledge_import_max_mb"),
    (SomConfig, {"novelty_threshold": -1.0}, "novelty_threshold"),
    (Ssga2Config, {"mutation_min_rad": 0.5, "mutation_max_rad": 0.1}, "mutation_max_rad"),
    (Ssga2Config, {"eta": float("nan")}, "eta"),
    (Ssga2Config, {"population": 2.5}, "population"),
    (Ssga2Config, {"fit_to_limits": "fast"}, "fit_to_limits"),
    (Ssga2Config, {"min_scale": 0.0}, "min_scale"),
    (SegmentationConfig, {"min_duration_s": 5.0, "max_duration_s": 4.0}, "max_duration_s"),
    (SegmentationConfig, {"rest_s": 0}, "rest_s"),
])
def test_bad_values(cls, kwargs, key):
    with pytest.raises(ConfigError) as err:
        cls(**kwargs)
    assert key in str(err.value) and "\n" not in str(err.value)


def test_defaults_are_valid():
    for cls in (FsnnConfig, SomConfig, Ssga2Config, SegmentationConfig):
        cls()
