"""Start-up: ``import nonholo`` and ``paper_case()`` load nothing the first result does not need.

A new process pays for every module it imports before its first result (issue 24: ≤ 1 s with warm caches), so
the optional dependencies (plotting, the LMI solver, symbolic algebra, tables, tuning, parallel sweeps, the MuJoCo
plant) and nonholo's own command-line, study, report, export and batch layers are imported only where they are
used.  Each check runs a fresh interpreter (no timing: only which modules it loaded), so a new module-level import
anywhere on the path of ``import nonholo`` fails here, naming the modules loaded (``python -X importtime`` shows
who imported them).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import pytest

import nonholo

#: Third-party packages the first result of the paper case does not use (numpy, scipy.linalg for the certificate's
#: check and numba it does use, and scipy.integrate the scipy backend).  cvxpy and clarabel only solve the LMI, which
#: paper_case() reads from the disk cache.
HEAVY_THIRD_PARTY = ("matplotlib", "cvxpy", "clarabel", "sympy", "pandas", "pyarrow", "optuna", "dask", "mujoco", "IPython", "PIL")
#: nonholo's layers above a single run.
LATER_NONHOLO = (
    "nonholo.cli",
    "nonholo.studies",
    "nonholo.plotting",
    "nonholo.report",
    "nonholo.export",
    "nonholo.plants",
    "nonholo.scenarios",
    "nonholo.compiled.batch",
    "nonholo.compiled.realtime",
)

PROBE = textwrap.dedent(
    """
    import json, sys, warnings
    warnings.simplefilter("ignore")
    import nonholo
    after_import = sorted(sys.modules)
    case = nonholo.paper_case()
    after_case = sorted(sys.modules)
    nonholo.simulate(case, 0.5, backend="compiled")
    after_compiled = sorted(sys.modules)
    nonholo.simulate(case, 0.5)
    print(json.dumps({"import": after_import, "paper_case": after_case, "compiled": after_compiled, "scipy": sorted(sys.modules)}))
    """
)

#: What the scipy backend alone needs: a compiled first result loads none of it.
SCIPY_BACKEND_ONLY = ("scipy.integrate", "scipy.optimize", "scipy.special", "scipy.sparse")


def _loaded(names: list[str], forbidden: tuple[str, ...]) -> list[str]:
    return sorted(m for m in names if any(m == f or m.startswith(f + ".") for f in forbidden))


@pytest.fixture(scope="module")
def probe():
    """The modules a fresh interpreter holds after ``import nonholo``, ``paper_case()`` (warm LMI cache), a first
    compiled run and then a scipy-backend run (the compiled core is compiled here first if it is not on disk)."""
    if os.environ.get("NONHOLO_LMI_CACHE", "1").strip().lower() in ("0", "off", "no", "false"):
        pytest.skip("NONHOLO_LMI_CACHE is off: paper_case() solves the LMI (cvxpy) in every process")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        case = nonholo.paper_case()  # writes the LMI solution to this session's cache if it is not there yet
        nonholo.simulate(case, 0.5, backend="compiled")  # and the compiled core to the disk cache
    src = str(Path(nonholo.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([src, *filter(None, [os.environ.get("PYTHONPATH")])])}
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("stage", ["import", "paper_case"])
def test_no_heavy_third_party_module_before_the_first_result(probe, stage):
    loaded = _loaded(probe[stage], HEAVY_THIRD_PARTY)
    assert not loaded, f"after {stage}: {loaded[:10]} imported; import them inside the functions that use them"


@pytest.mark.parametrize("stage", ["import", "paper_case"])
def test_no_later_nonholo_layer_before_the_first_result(probe, stage):
    loaded = _loaded(probe[stage], LATER_NONHOLO)
    assert not loaded, f"after {stage}: {loaded[:10]} imported; import them lazily (see nonholo/compiled/__init__.py)"


@pytest.mark.parametrize("stage", ["import", "paper_case", "compiled"])
def test_the_scipy_backend_is_loaded_only_by_a_scipy_backend_run(probe, stage):
    """A first compiled result needs neither scipy.integrate nor what it pulls in (scipy.optimize, scipy.special)."""
    loaded = _loaded(probe[stage], SCIPY_BACKEND_ONLY)
    assert not loaded, f"after {stage}: {loaded[:10]} imported; import scipy.integrate where the scipy backend integrates"


def test_the_probe_sees_what_a_single_run_does_import(probe):
    """The probe is not blind: the modules each first result needs are there."""
    for needed in ("numpy", "numba", "scipy.linalg", "nonholo.simulation.scipy_backend", "nonholo.cases.paper"):
        assert needed in probe["paper_case"], needed
    assert "nonholo.compiled.codegen" in probe["compiled"]
    assert any(m.startswith("nonholo_core_") for m in probe["compiled"]), "the compiled run imported no generated core"
    assert "scipy.integrate" in probe["scipy"]


def test_public_names_stay_importable_from_the_lazy_package():
    from nonholo import compiled

    for name in compiled.__all__:
        assert getattr(compiled, name) is not None, name
    assert set(compiled.__all__) <= set(dir(compiled))
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        compiled.no_such_name  # noqa: B018
