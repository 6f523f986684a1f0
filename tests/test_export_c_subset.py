"""The C export's translation (nonholo.export): Python's semantics kept, and a construct outside the subset, a block
written outside it or a stage without kernels refused in one line naming the kernel (or block), the file and line."""

from __future__ import annotations

import ctypes
import math
import subprocess
import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest
from c_export_support import CC, FLAGS

import nonholo
from nonholo.blocks import Block
from nonholo.errors import ExportError, ForceNotControllableWarning
from nonholo.export import export_c
from nonholo.export.c_files import translation_unit
from nonholo.export.c_program import Program, python_source
from nonholo.export.c_types import PRECISIONS, Arr
from nonholo.loop.stack import stack_empty


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        yield


def test_construct_outside_the_subset_is_named(tmp_path):
    def kernel_with_a_list(q, p, out):
        values = [q[0], q[1]]
        out[0] = values[0]

    with pytest.raises(ExportError) as exc:
        Program(PRECISIONS["double"]).specialize(python_source(kernel_with_a_list), (Arr((3,)), Arr((1,)), Arr((3,))))
    msg = str(exc.value)
    assert "kernel_with_a_list" in msg and "test_export_c_subset.py:" in msg and "[q[0], q[1]]" in msg and "List" in msg
    assert "\n" not in msg

    def kernel_with_a_float_index(q, p, out):
        out[0] = q[0.5 * p[0]]

    with pytest.raises(ExportError, match=r"an array index must be an int"):
        Program(PRECISIONS["double"]).specialize(python_source(kernel_with_a_float_index), (Arr((3,)), Arr((1,)), Arr((3,))))

    def kernel_reading_its_loop_variable_after_the_loop(q, p, out):
        for i in range(3):
            out[i] = q[i]
        out[0] = i  # Python keeps the last i; the C loop's variable ends with its loop

    with pytest.raises(ExportError, match=r"`out\[0\] = i`: i is read where it has no value yet"):
        Program(PRECISIONS["double"]).specialize(
            python_source(kernel_reading_its_loop_variable_after_the_loop), (Arr((3,)), Arr((1,)), Arr((3,)))
        )


def list_bias_actuate(k, t, q, dq, Bp, cfg, extra):
    for j in range(k.R):
        extra[j] += sum([cfg[k.O_bias + j]])  # a list: outside the C subset


@dataclass(frozen=True)
class ListBias(Block):
    """A block whose kernel builds a list (outside the C subset)."""

    bias: float = 0.1
    name: ClassVar[str] = "list_bias"
    kernels: ClassVar[dict] = {"actuate": list_bias_actuate}
    units: ClassVar[dict] = {"bias": "N·m"}

    def active(self, sizes):
        return True

    def parameters(self, sizes):
        return {"bias": np.full(sizes.r, self.bias)}


def test_block_outside_the_subset_is_refused_naming_the_block(tmp_path):
    case = nonholo.paper_case(blocks=[ListBias()])
    with pytest.raises(
        ExportError, match=r"block 'list_bias': kernel list_bias_actuate at hook 'actuate', .*test_export_c_subset.py:\d+.*List"
    ):
        export_c(case.controller, tmp_path, blocks=case.blocks)
    assert not (tmp_path / "nonholo_controller.c").exists()


def test_python_only_stage_is_refused(tmp_path):
    c = nonholo.paper_case().controller
    ctrl = nonholo.CascadedAdaptiveController(
        c.model, c.transform, c.reference, c.gains, c.initial_estimates, force_reference=lambda t: np.array([10.0])
    )
    with pytest.raises(ExportError, match=r"cannot export this controller to C: λ_d is a Python function") as exc:
        ctrl.export_c(tmp_path)
    assert "\n" not in str(exc.value)
    assert not (tmp_path / "nonholo_controller.c").exists()


def _fill_row(row, a):
    for j in range(row.shape[0]):
        row[j] = a * j


def _two(a, b):
    return a + b, a - b


def semantics_kernel(x, out):
    """Python semantics the translation must keep: int floor division and modulo, max/min, true division, tuple
    swaps, negative constant indices, while/break/continue, views, slices, and/or/not, tuple returns."""
    a, b, n = x[0], x[1], int(x[2])
    out[0] = n // 3
    out[1] = n % 3
    out[2] = max(a, b, 0.5)
    out[3] = min(a, b)
    out[4] = 7 / 2 if n < 0 else 1 / 4
    out[5] = a**2 + abs(b) + abs(n)
    s, c = math.sin(a), math.cos(a)
    s, c = c, s
    out[6] = s - 2.0 * c
    out[7] = x[-1]
    i, acc = 0, 0
    while True:
        i += 1
        if i > 5:
            break
        if i == 2:
            continue
        acc += i
    out[8] = acc
    out[9] = math.atan2(a, b) + math.hypot(a, b) + math.pi
    v = stack_empty((2, 3))
    v[:, :] = 1.5
    _fill_row(v[1], a)
    out[10] = v[1, 2] + v[0, 0] + v.shape[1]
    out[11] = 1.0 if (a > 0 and b > 0) or not (n != -7) else -1.0
    q0, q1 = _two(a, b)
    out[12] = q0 * q1 + float(n) / 2


@pytest.mark.skipif(CC is None, reason="no C compiler (cc or gcc) on this machine; .ci/run installs gcc")
def test_translation_keeps_python_semantics(tmp_path):
    program = Program(PRECISIONS["double"])
    root = program.specialize(python_source(semantics_kernel), (Arr((4,)), Arr((13,))))
    text = "#include <math.h>\ntypedef double nh__real;\n" + translation_unit(program, root)
    text += f"\nvoid entry(const double *x, double *out) {{ {root.cname}(x, out); }}\n"
    (tmp_path / "k.c").write_text(text)
    lib = tmp_path / "k.so"
    done = subprocess.run([CC, *FLAGS, "-fPIC", "-shared", "-o", str(lib), str(tmp_path / "k.c"), "-lm"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    entry = ctypes.CDLL(str(lib)).entry
    for x in ([0.3, -1.2, -7.0, 2.5], [-2.0, 0.7, 8.0, -1.0], [1.1, 2.2, -1.0, 0.0], [0.0, 0.0, 0.0, 3.0]):
        x = np.array(x)
        want, got = np.zeros(13), np.full(13, np.nan)
        semantics_kernel(x, want)
        entry(x.ctypes.data_as(ctypes.c_void_p), got.ctypes.data_as(ctypes.c_void_p))
        np.testing.assert_array_equal(got, want)


def _alias(q, out):
    x = q
    out[0] = x[0]


def _truth(q, out):
    out[0] = q[0] if q else 1.0


def _returns_array(q, out):
    return q


def _undefined(q, out):
    out[0] = not_defined_anywhere  # noqa: F821


def _tuple_value(q, out):
    a = (1, 2)
    out[0] = a[0]


def _copy_slice(q, out):
    out[0:2] = q[0:2]


@pytest.mark.parametrize(
    ("kernel", "why"),
    [
        (_alias, "`x = q`: an array can only be made by stack_empty"),
        (_truth, "`q`: the truth of an array is outside the C subset"),
        (_returns_array, "`q`: returning an array is outside the C subset"),
        (_undefined, "'not_defined_anywhere' is not defined"),
        (_tuple_value, "`(1, 2)`: Tuple expressions are outside the C subset"),
        (_copy_slice, "a slice can only be set to one number"),
    ],
)
def test_each_refusal_names_the_line_and_the_construct(kernel, why):
    with pytest.raises(ExportError) as exc:
        Program(PRECISIONS["double"]).specialize(python_source(kernel), (Arr((3,)), Arr((3,))))
    msg = str(exc.value)
    assert f"kernel test_export_c_subset.{kernel.__name__}, " in msg and "test_export_c_subset.py:" in msg
    assert why in msg and "\n" not in msg
