"""scripts/intensity_information.py: the normalised mutual information of class and intensity
against hand-made cases, and the simulator's figure against the real scan's (issue 23's
intensity question; the real labels are only measured)."""
import importlib.util
import os
import pathlib

import numpy as np
import pytest

import semfuse
from test_semfuse import SEQUENCE, shared

SCRIPT = pathlib.Path(__file__).resolve().parents[2] / "scripts" / "intensity_information.py"
spec = importlib.util.spec_from_file_location("intensity_information", SCRIPT)
info = importlib.util.module_from_spec(spec)
os.environ.setdefault("SEMFUSE_PYTHON", os.path.dirname(semfuse.__file__))
spec.loader.exec_module(info)


def test_intensity_that_gives_the_class_is_one_and_intensity_that_does_not_is_zero():
    classes = np.repeat(np.arange(4), 1000)
    exact, n = info.normalised_mi(classes, classes * 10.0 + 1)  # each class its own intensity
    assert n == 4000
    assert exact == pytest.approx(1.0, abs=1e-9)
    constant, _ = info.normalised_mi(classes, np.full(4000, 0.3))  # one bin: no information
    assert constant == pytest.approx(0.0, abs=1e-12)
    rng = np.random.default_rng(1)
    independent, _ = info.normalised_mi(classes, rng.random(4000))
    assert independent < 0.02  # only the finite sample's bias (32 bins x 4 classes of 1000)
    # A gain and an offset change nothing: the bins are the values' order.
    noisy = classes + rng.normal(0, 0.8, 4000)
    assert info.normalised_mi(classes, noisy)[0] == pytest.approx(info.normalised_mi(classes, 255 * noisy + 7)[0], abs=1e-12)


def test_the_simulators_intensity_says_far_more_of_the_class_than_a_real_sensors():
    space = semfuse.LabelSpace.semfuse15()
    assert SEQUENCE, "SEMFUSE_TEST_SEQUENCE is not set"
    sim = info.measure("sim", info.sim_flight(SEQUENCE, 1), space)
    real = info.measure("real", info.kitti_folder(shared("semantickitti_seq04"), "semantickitti", space, 1), space)
    assert sim["points"] > 10000 and real["points"] == 716835
    # Measured: the test's short campus flight 0.681 (ground 0.793; the 30 s flights 0.54 and 0.65),
    # SemanticKITTI 04 0.080 (ground classes 0.068).
    assert real["nmi"] == pytest.approx(0.080, abs=0.005)
    assert sim["nmi"] > 4 * real["nmi"]
    assert sim["ground_nmi"] > 4 * real["ground_nmi"]
