"""The text of the three files: ``nonholo_controller.h``, ``nonholo_controller.c`` and ``README.md``.

The functions here only lay out what :mod:`nonholo.export.api` gathered (:class:`Export`): the translated functions,
the packed parameters with their offsets, the initial state and the summary of the controller's constants.
"""

from __future__ import annotations

from dataclasses import dataclass

from .c_expr import HELPERS

__all__ = ["Export", "CODES", "header_text", "source_text", "translation_unit", "used_constants"]

#: The return codes of the C API: (macro suffix, value, meaning).
CODES = (
    ("OK", 0, "success: the outputs are written and the state advanced"),
    ("ERR_Q", 1, "q is not finite"),
    ("ERR_DQ", 2, "dq is not finite"),
    ("ERR_TIME", 3, "t is not finite or does not increase (t must be larger than the previous call's)"),
    ("ERR_CURRENT", 4, "a measured current is not finite"),
    (
        "ERR_SINGULAR",
        5,
        "the chained transform is singular at q (R2 loses rank, Assumption 3), or the law's output is not finite (an overflow)",
    ),
    ("ERR_NULL", 6, "a pointer argument is NULL"),
    ("ERR_DRIVE", 7, "the wrong update for this drive: an electric drive is driven by {p}_update_electric"),
)


@dataclass
class Export:
    """What the files are made of."""

    prefix: str
    precision: str
    n: int
    m: int
    r: int
    p: int
    nstate: int
    electric: bool
    force_loop: bool  # the force loop acts: an update with the measured constraint force is written too
    cfg: list  # values
    cfg_blocks: list  # (name, offset, size), in offset order
    state0: list
    functions: list  # C lines of every translated function, callees first
    prototypes: list
    entry: str  # C name of the translated update
    enums: dict
    reals: dict
    helpers: set
    summary: list  # comment lines: scenario, version, hash, gains, certificate, limits, period
    sample_period: float
    stack_bytes: int
    literal: object  # Precision.literal

    @property
    def up(self) -> str:
        return self.prefix.upper()


def _comment(lines) -> list[str]:
    return ["/*", *(f" * {ln}".rstrip() for ln in lines), " */"]


def header_text(e: Export) -> str:
    """``nonholo_controller.h``: sizes, codes, the state type and the API."""
    P, U = e.prefix, e.up
    lines = [*_comment(e.summary), f"#ifndef {U}_CONTROLLER_H", f"#define {U}_CONTROLLER_H", "", "#include <stddef.h>", ""]
    lines += ["#ifdef __cplusplus", 'extern "C" {', "#endif", ""]
    lines += [
        f"#define {U}_NQ {e.n} /* generalized coordinates q, dq */",
        f"#define {U}_NU {e.r} /* inputs: torques tau (or with an electric drive the voltages) */",
        f"#define {U}_NBETA {e.p} /* estimated parameters beta_hat */",
        f"#define {U}_NLAMBDA {e.m} /* constraints */",
        f"#define {U}_NSTATE {e.nstate} /* reals in the controller state */",
        f"#define {U}_ELECTRIC {int(e.electric)} /* 1: call {P}_update_electric (currents in, voltages out) */",
        f"#define {U}_FORCE_LOOP {int(e.force_loop)} /* 1: {P}_update_force takes the measured constraint force */",
        f"#define {U}_SAMPLE_PERIOD {e.literal(e.sample_period) if e.sample_period > 0 else '0.0'} /* s; 0: any rate */",
        "",
    ]
    lines += [f"#define {U}_{name} {value} /* {meaning.format(p=P)} */" for name, value, meaning in CODES]
    lines += [
        "",
        f"typedef {e.precision} {P}_real;",
        f"/* A controller state with static storage: `static {P}_state s; {P}_init(&s);` */",
        f"typedef struct {{ {P}_real v[{U}_NSTATE]; }} {P}_state;",
        "",
        f"size_t {P}_state_size(void);",
        f"int {P}_init(void *state);",
        f"int {P}_update(void *state, double t, const {P}_real *q, const {P}_real *dq, {P}_real *tau);",
    ]
    if e.force_loop and not e.electric:
        lines.append(
            f"int {P}_update_force(void *state, double t, const {P}_real *q, const {P}_real *dq, "
            f"const {P}_real *lambda_meas, {P}_real *tau);"
        )
    if e.electric:
        lines.append(
            f"int {P}_update_electric(void *state, double t, const {P}_real *q, const {P}_real *dq, "
            f"const {P}_real *current, {P}_real *voltage);"
        )
    lines += [f"void {P}_estimates(const void *state, {P}_real *beta_hat);", ""]
    lines += ["#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {U}_CONTROLLER_H */", ""]
    return "\n".join(lines)


def _cfg_lines(e: Export) -> list[str]:
    out = [f"static const nh__real nh__cfg[{max(len(e.cfg), 1)}] = {{"]
    for name, off, size in e.cfg_blocks:
        values = ", ".join(e.literal(v) for v in e.cfg[off : off + size])
        out.append(f"    /* O_{name} = {off} ({size}) */ {values},")
    return [*out, "};"]


def used_constants(specs) -> tuple[dict, dict, set]:
    """(int constants, real constants, helpers) that the C functions ``specs`` read, merged."""
    enums, reals, helpers = {}, {}, set()
    for s in specs:
        enums.update(s.enums)
        reals.update(s.reals)
        helpers |= s.helpers
    return enums, reals, helpers


def _constants(enums: dict, reals: dict, literal) -> list[str]:
    lines = []
    if enums:
        lines += ["enum {", *(f"    {name} = {value}," for name, value in sorted(enums.items())), "};"]
    lines += [f"static const nh__real {name} = {literal(v)};" for name, v in sorted(reals.items())]
    return lines


def translation_unit(program, root) -> str:
    """The C functions ``root`` reaches with the constants and helpers they use (no API; ``nh__real`` and ``math.h``
    must come first): what :func:`source_text` holds between the packed parameters and the API."""
    specs = program.reachable(root)
    enums, reals, helpers = used_constants(specs)
    lines = [*_constants(enums, reals, program.prec.literal), *(HELPERS[h] for h in sorted(helpers)), ""]
    lines += [*(s.prototype for s in specs), ""]
    for s in specs:
        lines += [*s.lines, ""]
    return "\n".join(lines)


def _update_function(e: Export, name: str, inputs: tuple, output: str, measured_force: bool) -> list[str]:
    """One update of the API: copy the inputs, run the translated update, check its output, restore the state on a
    nonzero code (the outputs are then not written)."""
    U, n, r, s, mm = e.up, e.n, e.r, e.nstate, max(e.m, 1)
    args = ["void *state", "double t", "const nh__real *q", "const nh__real *dq", *(f"const nh__real *{x}" for x in inputs)]
    pointers = ["state", "q", "dq", *inputs, output]
    cur = ["cur"] if e.electric else []
    lines = [
        f"int {e.prefix}_{name}({', '.join([*args, f'nh__real *{output}'])})",
        "{",
        "    nh__real *st = (nh__real *)state;",
        f"    nh__real saved[{s}], qv[{n}], dqv[{n}], {''.join(f'{c}[{r}], ' for c in cur)}lam[{mm}], lam_c[{mm}], out[{r}];",
        "    int i, code;",
        f"    if ({' || '.join('!' + x for x in pointers)}) return {U}_ERR_NULL;",
        f"    if (!isfinite(t)) return {U}_ERR_TIME;",
        f"    for (i = 0; i < {s}; i++) saved[i] = st[i];",
        f"    for (i = 0; i < {n}; i++) {{ qv[i] = q[i]; dqv[i] = dq[i]; }}",
        *([f"    for (i = 0; i < {r}; i++) cur[i] = current[i];"] if e.electric else []),
        f"    for (i = 0; i < {mm}; i++) lam[i] = "
        + ("lambda_meas[i];" if measured_force else "0;  /* no measured force: the force loop uses lambda_d */"),
        f"    code = {e.entry}({', '.join(['(nh__real)t', 'qv', 'dqv', *cur, 'lam', '1' if measured_force else '0', 'st', 'nh__cfg', 'out', 'lam_c'])});",
        f"    if (code == {U}_OK) {{ for (i = 0; i < {r}; i++) if (!isfinite(out[i])) code = {U}_ERR_SINGULAR; }}",
        f"    if (code != {U}_OK) {{ for (i = 0; i < {s}; i++) st[i] = saved[i]; return code; }}",
        f"    for (i = 0; i < {r}; i++) {output}[i] = out[i];",
        f"    return {U}_OK;",
        "}",
        "",
    ]
    return lines


def _api(e: Export) -> list[str]:
    P, U, s = e.prefix, e.up, e.nstate
    lines = [
        f"size_t {P}_state_size(void) {{ return sizeof(nh__real) * {U}_NSTATE; }}",
        "",
        f"int {P}_init(void *state)",
        "{",
        "    int i;",
        f"    if (!state) return {U}_ERR_NULL;",
        f"    for (i = 0; i < {s}; i++) ((nh__real *)state)[i] = nh__state0[i];",
        f"    return {U}_OK;",
        "}",
        "",
    ]
    if e.electric:
        lines += [f"int {P}_update(void *state, double t, const nh__real *q, const nh__real *dq, nh__real *tau)", "{"]
        lines += ["    (void)state; (void)t; (void)q; (void)dq; (void)tau;", f"    return {U}_ERR_DRIVE;", "}", ""]
        lines += _update_function(e, "update_electric", ("current",), "voltage", False)
    else:
        lines += _update_function(e, "update", (), "tau", False)
        if e.force_loop:
            lines += _update_function(e, "update_force", ("lambda_meas",), "tau", True)
    lines += [
        f"void {P}_estimates(const void *state, nh__real *beta_hat)",
        "{",
        "    int j;",
        "    if (!state || !beta_hat) return;",
        f"    for (j = 0; j < {e.p}; j++) beta_hat[j] = ((const nh__real *)state)[{2 + e.p} + j];",
        "}",
        "",
    ]
    return lines


def source_text(e: Export) -> str:
    """``nonholo_controller.c``: the constants, the translated functions and the API."""
    lines = [*_comment(e.summary), "#include <math.h>", "", '#include "nonholo_controller.h"', ""]
    lines += [f"typedef {e.prefix}_real nh__real;", ""]
    lines += ["/* the structure's sizes, flags and the offsets into the packed parameters (names of the binding) */"]
    lines += _constants(e.enums, e.reals, e.literal) + [""]
    lines += ["/* the packed parameters cfg (nonholo.loop.assemble.pack_parameters), block by block */", *_cfg_lines(e), ""]
    lines += [f"static const nh__real nh__state0[{e.nstate}] = {{{', '.join(e.literal(v) for v in e.state0)}}};", ""]
    lines += [HELPERS[h] for h in sorted(e.helpers)]
    lines += ["", "/* the real-time update and every kernel it calls, translated from the generated module */"]
    lines += [*e.prototypes, ""]
    for fn in e.functions:
        lines += [*fn, ""]
    lines += ["/* the API */", *_api(e)]
    return "\n".join(lines)
