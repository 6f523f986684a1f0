"""The generator of the compiled core, unit-tested on small synthetic loop kernels, and its cache key.

The synthetic kernels below are loop kernels like those of ``nonholo.loop``: plain functions whose first
parameter is the binding ``k``.  Each test checks one job of the generator (unbinding, folding of the
branches a structure never takes, inlining of kernels that return nothing, stage kernels bound by name,
the errors for a kernel that breaks the rules) by running the generated module and comparing it with the
same functions run as Python with a namespace as the binding.
"""

from __future__ import annotations

import ast
import math
import types
import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

import nonholo
from nonholo.compiled import cachekey, codegen, inline
from nonholo.controllers.baselines import baseline_case
from nonholo.errors import InputError
from nonholo.loop.markers import entry
from nonholo.loop.stack import stack_empty

pytestmark = pytest.mark.filterwarnings("ignore::nonholo.compiled.codegen.CompilationCacheWarning")


# ---------------------------------------------------------------- synthetic loop kernels
def scale_into(k, x, out):
    """out = gain x (a kernel that returns nothing: inlined)."""
    for i in range(k.N):
        out[i] = k.GAIN * x[i]


def norm(k, x):
    """|x| (a kernel that returns a value: a function of its own)."""
    s = 0.0
    for i in range(k.N):
        s += x[i] * x[i]
    return math.sqrt(s)


def with_option(k, x, out):
    """Adds the offset only under the structure flag (folded at generation)."""
    if k.ON:
        for i in range(k.N):
            out[i] += k.OFFSET
    else:
        out[0] -= 1000.0


@entry
def synthetic_entry(k, x, out):
    """out = stage(gain x) (+ the offset under the flag); returns |out|."""
    tmp = stack_empty((k.N,))
    scale_into(k, x, tmp)
    k.st_apply(tmp, out)
    with_option(k, x, out)
    return norm(k, out)


def stage_apply(x, out):
    """A stage kernel (no binding): out = x + 1."""
    for i in range(x.shape[0]):
        out[i] = x[i] + 1.0


def unbound_name(k, x):
    """Reads a binding name no structure defines."""
    return x[0] * k.NOT_DEFINED


def uses_a_list(k, x):
    """Reads a global that is not a loop kernel, a helper, math or np."""
    return x[0] * len(_A_LIST)


_A_LIST = [1, 2, 3]


def _binding(**values):
    return types.SimpleNamespace(st_apply=stage_apply, **values)


def _compile(entries: dict, constants: dict, kernels=(("st_apply", stage_apply),)):
    src = codegen.module_source(entries, constants, kernels, label="synthetic", key="test", persistent=False)
    module = types.ModuleType("synthetic_core")
    module.__dict__["_KERNELS"] = dict(kernels)
    exec(compile(src, "<synthetic>", "exec"), module.__dict__)
    return src, module


# ---------------------------------------------------------------- source transformations
def test_bind_source_removes_the_binding():
    node = inline.kernel_tree(scale_into)
    bound = inline.bind_source(node, "scale_into_bound", {"GAIN": "GAIN", "N": "N"}, {})
    text = ast.unparse(bound)
    assert [a.arg for a in bound.args.args] == ["x", "out"]
    assert "k." not in text and "GAIN * x[i]" in text and "range(N)" in text
    # the call of another kernel loses its k argument and is renamed as asked
    node = inline.kernel_tree(synthetic_entry)
    text = ast.unparse(inline.bind_source(node, "e", {"st_apply": "st_apply"}, {"scale_into": "scale_into_g"}))
    assert "scale_into_g(x, tmp)" in text and "st_apply(tmp, out)" in text and "(k," not in text


def test_bind_source_rejects_a_binding_used_otherwise():
    def leaks(k, x):
        y = k
        return y.N

    with pytest.raises(SyntaxError, match="binding k"):
        inline.bind_source(inline.kernel_tree(leaks), "leaks", {}, {})


def test_fold_constants_keeps_only_the_branch_taken():
    node = inline.kernel_tree(with_option)
    on = ast.unparse(inline.fold_constants(inline.bind_source(node, "f", {}, {}), {"ON": True}))
    off = ast.unparse(inline.fold_constants(inline.bind_source(node, "f", {}, {}), {"ON": False}))
    assert "OFFSET" in on and "1000.0" not in on and "if " not in on
    assert "OFFSET" not in off and "1000.0" in off and "if " not in off
    # a test on a run-time value is kept
    assert "if x" in inline.fold_constants("if x > N:\n    y = 1\n", {"N": 3})


def test_expand_macros_inlines_and_renames_apart():
    src = (
        "@macro\ndef add(a, b, out):\n    t = a + b\n    out[0] = t\n\n"
        "def f(x, y, out):\n    t = 5.0\n    add(x, y, out)\n    add(t, y, out)\n    return t\n"
    )
    text = inline.expand_macros(src)
    assert "def add" not in text and "add(" not in text
    ns: dict = {}
    exec(text, ns)
    out = np.zeros(1)
    assert ns["f"](1.0, 2.0, out) == 5.0  # the macro's own t did not overwrite the caller's
    assert out[0] == 7.0
    with pytest.raises(SyntaxError, match="must not return"):
        inline.expand_macros("@macro\ndef bad(a):\n    return a\n\ndef f(x):\n    bad(x)\n")


# ---------------------------------------------------------------- whole modules
@pytest.mark.parametrize("on", [True, False])
def test_generated_module_matches_the_python_path(on):
    constants = {"N": 3, "GAIN": 2.5, "OFFSET": 0.25, "ON": on}
    src, module = _compile({"synthetic_entry": synthetic_entry}, constants)
    tree = ast.parse(src)
    defs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    # the kernel that returns nothing is inlined; the one that returns a value is a function of its own
    assert "scale_into" not in defs and "with_option" not in defs and {"synthetic_entry", "norm"} <= set(defs)
    body = ast.unparse(defs["synthetic_entry"])
    assert ("OFFSET" in body) == on and ("1000.0" in body) == (not on) and "if " not in body
    x = np.array([0.5, -1.0, 2.0])
    out_py, out_c = np.zeros(3), np.zeros(3)
    expect = synthetic_entry(_binding(**constants), x, out_py)
    got = module.synthetic_entry(x, out_c)
    assert_allclose(out_c, out_py, rtol=0, atol=1e-15)
    assert_allclose(got, expect, rtol=1e-15)
    # and the values themselves, written independently
    ref = 2.5 * x + 1.0 + (0.25 if on else 0.0)
    if not on:
        ref[0] -= 1000.0
    assert_allclose(out_py, ref, rtol=0, atol=1e-15)


def _calls(node) -> set[str]:
    return {n.func.id for n in ast.walk(node) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}


def test_a_shared_kernel_is_one_strict_function_in_the_integrators_and_inlined_elsewhere(structure):
    from nonholo.compiled import emit

    defs = {n.name: n for n in ast.parse(emit.generate_source(structure, "t", True)).body if isinstance(n, ast.FunctionDef)}
    strict = defs["observe__strict"]
    keywords = {kw.arg for kw in strict.decorator_list[0].keywords}
    assert "fastmath" not in keywords and {"no_cpython_wrapper", "error_model"} <= keywords
    for method in emit.METHODS:  # each integrator calls the one function instead of four copies
        assert "observe__strict" in _calls(defs[f"integrate_{method}"])
    # the sampled loop is compiled with fastmath: there the kernel stays inlined, as before
    assert "fastmath" in {kw.arg for kw in defs["zoh"].decorator_list[0].keywords}
    assert not {"observe", "observe__strict"} & _calls(defs["zoh"]) and "dt_observe" in ast.unparse(defs["zoh"])
    assert "observe" not in defs


def test_missing_binding_names_are_named():
    with pytest.raises(InputError, match="NOT_DEFINED"):
        codegen.module_source({"unbound_name": unbound_name}, {"N": 3}, (), label="t", key="t", persistent=False)


def test_foreign_globals_are_refused_with_the_kernel_named():
    with pytest.raises(InputError, match=r"uses_a_list uses '_A_LIST' \(list\)"):
        codegen.module_source({"uses_a_list": uses_a_list}, {}, (), label="t", key="t", persistent=False)


# ---------------------------------------------------------------- the cache key
@pytest.fixture(scope="module")
def structure(paper):
    from nonholo.loop.assemble import loop_structure
    from nonholo.sensors import ForceSensor

    return loop_structure(paper.plant, paper.controller, ForceSensor(), paper.conditions)


def _loop_kernel_modules(blocks: bool = False) -> set[str]:
    """Every module of nonholo.loop that defines a loop kernel (read from the files, not from the generator); with
    ``blocks``, those of them that define a block class (their kernels are reached through the case's blocks)."""
    from pathlib import Path

    found = set()
    for path in (Path(codegen.__file__).parents[1] / "loop").glob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        if any(isinstance(n, ast.FunctionDef) and n.args.args and n.args.args[0].arg == "k" for n in tree.body):
            is_block = any(isinstance(n, ast.ClassDef) and any(getattr(b, "id", None) == "Block" for b in n.bases) for n in tree.body)
            if is_block == blocks:
                found.add(f"nonholo.loop.{path.stem}")
    return found


def test_every_loop_module_is_in_the_key():
    modules = set(codegen.loop_modules())
    assert len(_loop_kernel_modules()) >= 10  # the file scan finds the loop (law, plant, closed_loop, …)
    missing = _loop_kernel_modules() - modules
    assert not missing, f"loop modules with kernels that the cache key does not hash: {sorted(missing)}"
    assert {"nonholo.compiled.emit", "nonholo.compiled.cachekey", "nonholo.compiled.inline", "nonholo.compiled.intrinsics"} <= modules


def test_editing_any_loop_module_changes_the_key(structure, monkeypatch):
    """An edit of any module the generated code is made of (seen as a new file digest) gives a new key."""
    base, _ = codegen.structure_key(structure)
    real = cachekey.module_digest
    for modname in codegen.loop_modules():
        monkeypatch.setattr(cachekey, "module_digest", lambda m, edited=modname: "edited" if m == edited else real(m))
        assert codegen.structure_key(structure)[0] != base, f"editing {modname} does not change the cache key"
    monkeypatch.setattr(cachekey, "module_digest", real)
    assert codegen.structure_key(structure)[0] == base


def test_editing_a_built_in_block_module_changes_the_key_of_the_cases_that_use_it(monkeypatch):
    """The built-in blocks' modules (the input disturbance's, composite adaptation's) are hashed through the block's
    declaration."""
    import dataclasses

    from nonholo.conditions import Conditions, InputDisturbance
    from nonholo.loop.assemble import loop_structure
    from nonholo.sensors import ForceSensor

    mods = _loop_kernel_modules(blocks=True)
    assert {"nonholo.loop.disturbance", "nonholo.loop.wheel_friction", "nonholo.loop.torque_limits"} <= mods
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        composite = nonholo.paper_case(composite=True)  # the controller's block (loop/composite.py)
    case = dataclasses.replace(
        composite, conditions=Conditions(disturbance=InputDisturbance(amplitude=0.05), friction_viscous=1e-3)
    )  # every built-in block
    baseline = baseline_case(case, "fukao")  # the Kanayama law's block (loop/kanayama.py)
    structures = [loop_structure(c.plant, c.controller, ForceSensor(), c.conditions) for c in (case, baseline)]
    bases = [codegen.structure_key(st)[0] for st in structures]
    real = cachekey.module_digest
    for modname in mods:
        monkeypatch.setattr(cachekey, "module_digest", lambda m, edited=modname: "edited" if m == edited else real(m))
        changed = [codegen.structure_key(st)[0] != b for st, b in zip(structures, bases)]
        assert any(changed), f"editing {modname} does not change the cache key"
        expected = {"nonholo.loop.composite": [True, False], "nonholo.loop.kanayama": [False, True]}  # only where used
        assert changed == expected.get(modname, changed), (modname, changed)


def test_editing_a_stage_kernel_or_the_binding_changes_the_key(structure, monkeypatch):
    import dataclasses

    from nonholo.loop.assemble import loop_structure
    from nonholo.sensors import ForceSensor

    base, _ = codegen.structure_key(structure)
    mass_module = dict(structure.kernels)["pl_mass_matrix"].__module__
    real = cachekey.module_digest
    monkeypatch.setattr(cachekey, "module_digest", lambda m: "edited" if m == mass_module else real(m))
    assert codegen.structure_key(structure)[0] != base
    monkeypatch.setattr(cachekey, "module_digest", real)
    # any flag or size of the structure is part of the key (derived from the binding, no list of flags)
    for change in ({"safeguards": True}, {"force_loop": True}, {"known_terms": True}):
        assert codegen.structure_key(dataclasses.replace(structure, **change))[0] != base, change
    # a law at the control hook (a baseline's block) is a block of the structure, so part of the key
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        law = baseline_case(nonholo.paper_case(), "kanayama-ct")
    blocks = loop_structure(law.plant, law.controller, ForceSensor(), law.conditions).blocks
    assert codegen.structure_key(dataclasses.replace(structure, blocks=blocks))[0] != base


def test_an_edit_of_scipys_tableaux_changes_the_key(structure, monkeypatch):
    """The tableaux are hashed by scipy's version and the files that hold them (no scipy.integrate import for the key)."""
    import scipy

    base, _ = codegen.structure_key(structure)
    files = [str(Path(scipy.__file__).parent / name) for name in cachekey.TABLEAU_FILES]
    assert all(Path(f).is_file() for f in files), files  # else the key falls back to the values themselves
    real = cachekey._file_digest
    for edited in files:
        monkeypatch.setattr(cachekey, "_file_digest", lambda p, edited=edited: "edited" if p == edited else real(p))
        assert codegen.structure_key(structure)[0] != base, f"editing {edited} does not change the cache key"
    monkeypatch.setattr(cachekey, "_file_digest", real)
    monkeypatch.setattr(scipy, "__version__", "0.0.0")
    assert codegen.structure_key(structure)[0] != base
    monkeypatch.undo()
    monkeypatch.setattr(cachekey, "TABLEAU_FILES", ("integrate/_ivp/no_such_file.py",))  # a scipy without the sources
    key = codegen.structure_key(structure)[0]
    assert key != base and key == codegen.structure_key(structure)[0]  # then the values themselves are hashed
