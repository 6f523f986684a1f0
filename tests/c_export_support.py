"""Build an exported controller with the system C compiler and drive it through ctypes (tests/test_export_c.py)."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np

CC = shutil.which("cc") or shutil.which("gcc")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"]


def compile_shared(folder: Path, name: str = "libnh.so") -> Path:
    """``cc -std=c99 -Wall -Wextra -Werror -O2 -fPIC -shared`` of the exported source; a warning fails the build."""
    lib = folder / name
    done = subprocess.run(
        [CC, *FLAGS, "-fPIC", "-shared", "-o", str(lib), str(folder / "nonholo_controller.c"), "-lm"], capture_output=True, text=True
    )
    assert done.returncode == 0, f"the exported C does not compile cleanly:\n{done.stderr}"
    return lib


class CController:
    """An exported controller loaded through ctypes: ``update(t, q, dq)`` → (code, τ)."""

    def __init__(self, folder: Path, prefix: str = "nh", precision: str = "double", electric: bool = False) -> None:
        self.lib = ctypes.CDLL(str(compile_shared(folder, f"lib{prefix}_{precision}.so")))
        self.real = ctypes.c_double if precision == "double" else ctypes.c_float
        self.dtype = np.float64 if precision == "double" else np.float32
        ptr = ctypes.POINTER(self.real)
        self.f = {n: getattr(self.lib, f"{prefix}_{n}") for n in ("state_size", "init", "update", "estimates")}
        self.f["state_size"].restype = ctypes.c_size_t
        self.f["init"].argtypes = [ctypes.c_void_p]
        self.f["update"].argtypes = [ctypes.c_void_p, ctypes.c_double, ptr, ptr, ptr]  # t is a double in every build
        self.f["estimates"].argtypes = [ctypes.c_void_p, ptr]
        self.f["estimates"].restype = None
        if electric:
            self.f["update_electric"] = getattr(self.lib, f"{prefix}_update_electric")
            self.f["update_electric"].argtypes = [ctypes.c_void_p, ctypes.c_double, ptr, ptr, ptr, ptr]
        if hasattr(self.lib, f"{prefix}_update_force"):
            self.f["update_force"] = getattr(self.lib, f"{prefix}_update_force")
            self.f["update_force"].argtypes = [ctypes.c_void_p, ctypes.c_double, ptr, ptr, ptr, ptr]
        self.state_bytes = int(self.f["state_size"]())
        self.state = np.zeros(self.state_bytes // np.dtype(self.dtype).itemsize, dtype=self.dtype)
        self.nu = None
        assert self.f["init"](self.state.ctypes.data) == 0

    def _p(self, a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(self.real))

    def update(self, t, q, dq, nu: int, current=None, lam=None):
        q = np.ascontiguousarray(q, dtype=self.dtype)
        dq = np.ascontiguousarray(dq, dtype=self.dtype)
        out = np.full(nu, 7.0, dtype=self.dtype)  # a sentinel: an error must not write the outputs
        if lam is not None:
            lv = np.ascontiguousarray(lam, dtype=self.dtype)
            code = self.f["update_force"](self.state.ctypes.data, t, self._p(q), self._p(dq), self._p(lv), self._p(out))
        elif current is None:
            code = self.f["update"](self.state.ctypes.data, t, self._p(q), self._p(dq), self._p(out))
        else:
            cur = np.ascontiguousarray(current, dtype=self.dtype)
            code = self.f["update_electric"](self.state.ctypes.data, t, self._p(q), self._p(dq), self._p(cur), self._p(out))
        return int(code), out.astype(np.float64)

    def estimates(self, p: int) -> np.ndarray:
        out = np.zeros(p, dtype=self.dtype)
        self.f["estimates"](self.state.ctypes.data, self._p(out))
        return out.astype(np.float64)


def closed_loop(case, drivers, t_final: float = 20.0, rate: float = 1000.0):
    """The sampled loop of the real-time face: every 1/rate s each driver gets the plant's (t, q, q̇) and returns τ;
    the first driver's τ is held over one classical RK4 step of the true plant (the compiled ``plant_accel``).

    Returns (final q, the largest |τ_i − τ_0| over the run for each other driver, the largest |τ_0|, every τ_0).
    """
    from nonholo.compiled import compile_case

    cc = compile_case(case, warm=())
    accel, cfg = cc.module.plant_accel, np.ascontiguousarray(cc.cfg, dtype=np.float64)
    n, m = case.plant.n_coords, case.plant.n_constraints
    q, dq = np.array(case.initial.q, float), np.array(case.initial.dq, float)
    ddq, lam = np.zeros(n), np.zeros(m)

    def f(t, x, v, tau):
        accel(t, x, v, tau, cfg, ddq, lam)
        return v.copy(), ddq.copy()

    h = 1.0 / rate
    worst = np.zeros(len(drivers) - 1)
    taus = []
    for step in range(int(round(t_final * rate)) + 1):
        t = step * h
        outs = [d(t, q, dq) for d in drivers]
        tau = outs[0]
        taus.append(tau)
        for i, other in enumerate(outs[1:]):
            worst[i] = max(worst[i], float(np.abs(other - tau).max()))
        k1 = f(t, q, dq, tau)
        k2 = f(t + h / 2, q + h / 2 * k1[0], dq + h / 2 * k1[1], tau)
        k3 = f(t + h / 2, q + h / 2 * k2[0], dq + h / 2 * k2[1], tau)
        k4 = f(t + h, q + h * k3[0], dq + h * k3[1], tau)
        q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        dq = dq + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    taus = np.array(taus)
    return q, worst, float(np.abs(taus).max()), taus


def c_driver(ctrl: CController, nu: int):
    def drive(t, q, dq):
        code, tau = ctrl.update(t, q, dq, nu)
        assert code == 0, f"nh_update returned {code} at t={t}"
        return tau

    return drive
