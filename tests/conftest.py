"""Shared fixtures and the tolerances of the test-suite, declared in one place."""

from __future__ import annotations

import importlib.util
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import nonholo

#: Tolerances (absolute unless stated) used across the tests.
TOL = {
    "identity": 1e-12,  # algebraic identities in floating point
    "fd": 1e-6,  # central finite differences, step 1e-6
    "lmi": 1e-9,  # LMI certificates
    "sim_final_pos": 1e-2,  # m, paper case position error at 20 s (issue 2)
    "zoh_vs_cont": 1e-4,  # 1 kHz ZOH against continuous control, final state
}


@pytest.fixture(scope="session")
def paper():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case()


@pytest.fixture(scope="session")
def paper_result(paper):
    return nonholo.simulate(paper, t_final=20.0)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def example():
    """examples/custom_block.py as the module ``custom_block``, one object per process (its kernels are cached on disk
    by module and source, like the package's; test_export_c*.py load it the same way)."""
    if "custom_block" not in sys.modules:
        spec = importlib.util.spec_from_file_location("custom_block", Path(__file__).resolve().parents[1] / "examples" / "custom_block.py")
        sys.modules["custom_block"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["custom_block"])
    return sys.modules["custom_block"]
