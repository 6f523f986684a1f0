"""The loop's small dense linear algebra (loop/linalg.py) and the per-run bookkeeping of a compiled run."""

from __future__ import annotations

import numpy as np
import pytest

from nonholo import RecordOptions, RunStatus
from nonholo.loop.linalg import solve2
from nonholo.simulation.scipy_backend import record_grid

#: Tolerances of this file: a 2×2 solve against LAPACK (relative to κ(A)·|x|), and bit-for-bit.
TOL = {"solve2": 1e-13, "exact": 0.0}


def test_solve2_matches_lapack_on_random_and_ill_conditioned_systems():
    rng = np.random.default_rng(7)
    for scale in (1.0, 1e-6, 1e6):
        for _ in range(200):
            A = rng.normal(size=(2, 2)) * scale
            b = rng.normal(size=2)
            x = np.array(solve2(A[0, 0], A[0, 1], A[1, 0], A[1, 1], b[0], b[1]))
            ref = np.linalg.solve(A, b)
            bound = TOL["solve2"] * np.linalg.cond(A) * np.abs(ref).max()
            assert np.abs(x - ref).max() <= bound, (A, b, x, ref)
            assert np.abs(A @ x - b).max() <= TOL["solve2"] * np.linalg.cond(A) * (np.abs(A).max() * np.abs(x).max() + np.abs(b).max())


def test_solve2_is_not_the_transposed_or_sign_flipped_solve():
    A = np.array([[2.0, 1.0], [-3.0, 4.0]])
    b = np.array([1.0, 2.0])
    x = np.array(solve2(A[0, 0], A[0, 1], A[1, 0], A[1, 1], b[0], b[1]))
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=TOL["solve2"], atol=0)
    assert np.abs(x - np.linalg.solve(A.T, b)).max() > 0.1
    assert np.abs(x + np.linalg.solve(A, b)).max() > 0.1


def test_solve2_of_a_singular_system_is_not_finite_when_compiled():
    """The compiled core (numba, error_model='numpy') gets non-finite x, which its finiteness checks report."""
    numba = pytest.importorskip("numba")
    x = numba.njit(error_model="numpy")(solve2)(1.0, 2.0, 2.0, 4.0, 1.0, 1.0)
    assert not all(np.isfinite(x))
    with pytest.raises(ZeroDivisionError):  # the Python path, as before
        solve2(1.0, 2.0, 2.0, 4.0, 1.0, 1.0)


@pytest.mark.parametrize(("t_final", "interval"), [(20.0, 0.01), (20.0, 20.0), (1.0, 1e-3), (7.3, 0.1), (0.3, 0.7), (1e-9, 1e-9)])
def test_record_grid_is_linspace_bit_for_bit(t_final, interval):
    grid = record_grid(t_final, RecordOptions(interval=interval))
    n = int(round(t_final / interval))
    ref = np.linspace(0.0, t_final, n + 1) if n >= 1 else np.array([0.0, t_final])
    assert grid.shape == ref.shape and grid.dtype == np.float64
    assert np.array_equal(grid, ref), np.abs(grid - ref).max()
    assert grid[0] == 0.0 and grid[-1] == t_final


def test_run_status_from_code_returns_each_member_and_refuses_others():
    for member in RunStatus:
        assert RunStatus.from_code(member.code) is member
        assert RunStatus.from_code(float(member.code)) is member
    with pytest.raises(ValueError, match="unknown run status code 99"):
        RunStatus.from_code(99)
