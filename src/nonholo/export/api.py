"""``export_c``: a controller's real-time update as dependency-free C (docs/export_c.md).

The C is translated from the generated module of the controller's loop structure
(:func:`nonholo.compiled.emit.realtime_source`: the text numba compiles), so a change to the law changes the
Python, numba and C paths alike; the controller's values (gains, estimates, limits) are baked in as the packed
parameter vector the other paths read at run time.
"""

from __future__ import annotations

import ast
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

from ..compiled.emit import realtime_source
from ..conditions import Conditions
from ..controllers.realtime_face import new_realtime_state
from ..errors import ExportError, InputError
from ..files import atomic_write_text
from ..loop.assemble import loop_structure, pack_parameters, python_only_reasons
from ..loop.binding import PythonBinding
from ..loop.structure import python_kernel
from ..sensors import ForceSensor
from .c_files import Export, header_text, source_text, used_constants
from .c_program import Program, check_syntax, generated_functions, python_source
from .c_readme import readme_text
from .c_summary import law_title, summary_lines
from .c_types import BOOL, PRECISIONS, REAL, Arr

__all__ = ["ExportedController", "export_c", "export_case", "controller_conditions", "check_options", "FILES"]

#: The files :func:`export_c` writes into its folder.
FILES = ("nonholo_controller.h", "nonholo_controller.c", "README.md")


@dataclass(frozen=True)
class ExportedController:
    """What :func:`export_c` wrote.

    Attributes
    ----------
    folder, header, source, readme : Path
        The folder and its three files.
    precision, prefix : str
        As given.
    state_bytes : int
        ``nh_state_size()``.
    stack_bytes : int
        An estimate, not a bound, of the stack one update uses: the declared locals of the deepest call chain and the
        API wrapper's (a compiler may use less, e.g. gcc -O2, or more, e.g. -O0; the README says how to measure).
    source_hash : str
        SHA-256 of the generated real-time module's text and of every translated kernel's source.
    """

    folder: Path
    header: Path
    source: Path
    readme: Path
    precision: str
    prefix: str
    state_bytes: int
    stack_bytes: int
    source_hash: str


def controller_conditions(conditions: Conditions | None) -> Conditions | None:
    """The controller-side part of ``conditions`` (torque and rate limits, the control period); the rest acts on the
    plant, and on a robot the delay, the noise and the friction are the robot's own."""
    return None if conditions is None else conditions.controller_side()


def _plant_side(conditions: Conditions | None) -> list[str]:
    """The conditions the C leaves to the robot (they act on the plant: on a robot they are its own)."""
    if conditions is None:
        return []
    c, out = conditions, []
    out += [f"delay = {c.delay:g} s"] if c.delay > 0 else []
    for name in ("noise_q_std", "noise_dq_std", "friction_viscous", "friction_coulomb"):
        v = getattr(c, name)
        if any(x > 0 for x in (v if isinstance(v, tuple) else (v,))):
            out.append(f"{name} = {v}")
    return out


def check_options(precision, prefix) -> None:
    """Refuse, in one line, a precision that is not ``'double'`` or ``'float'`` or a prefix that is not a C identifier
    prefix the generated names can take (the CLI and :func:`export_c` share this check).

    A prefix ends in a letter or a digit: ``P_real`` and the other API names must not run into the file's internal
    names ``nh__*`` (``--prefix nh_`` would give ``typedef nh__real nh__real;``) nor hold a double underscore.
    """
    if precision not in PRECISIONS:
        raise InputError(f"precision={precision!r} is not a C precision; give 'double' or 'float'")
    if not isinstance(prefix, str) or not re.fullmatch(r"[A-Za-z](?:[A-Za-z0-9_]{0,29}[A-Za-z0-9])?", prefix) or "__" in prefix:
        raise InputError(
            f"prefix={prefix!r} is not a C identifier prefix; give letters, digits and single _ starting with a letter "
            "and ending in a letter or digit, e.g. 'nh'"
        )


def _check_folder(out, create: bool = True) -> Path:
    """The output folder: an existing file is refused; created (with its parents) only when ``create``, after the
    translation succeeded, so that a refused export leaves no folder behind."""
    out = Path(out).expanduser()
    if out.exists() and not out.is_dir():
        raise InputError(f"export_c: {str(out)!r} is an existing file; give a folder (created if missing)")
    if not create:
        return out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(
            f"export_c: cannot create the folder {str(out)!r} ({exc.strerror or exc}); give a folder you can write to"
        ) from None
    return out


def _refuse_python_only(st, blocks) -> None:
    reasons = python_only_reasons(st)
    if reasons:
        raise ExportError(f"cannot export this controller to C: {'; '.join(reasons)}; give stages with kernels (docs/export_c.md)")
    for spec in st.blocks:
        for hook, fn in spec.kernels:
            fn = python_kernel(fn)
            check_syntax(python_source(fn, f"block {spec.name!r}: kernel {fn.__qualname__} at hook {hook!r}"))


def _entry_types(k, st, ncfg: int, electric: bool) -> tuple:
    n, m, r = Arr((k.N,)), Arr((k.M,)), Arr((k.R,))
    state, cfg = Arr((k.NSTATE,)), Arr((ncfg,))
    if electric:
        return (REAL, n, n, r, m, BOOL, state, cfg, r, m)
    return (REAL, n, n, m, BOOL, state, cfg, r, m)


def _cfg_blocks(layout: dict, total: int) -> list:
    """The named blocks of cfg in offset order, gaps named ``unused``, so that the C initialiser covers every entry."""
    blocks, at = [], 0
    for name, off, size in sorted(((nm, off, size) for nm, (off, size) in layout.items() if size > 0), key=lambda b: b[1]):
        if off < at:
            raise ExportError(f"the packed parameter blocks overlap at {name} (offset {off} < {at}); report this as a bug")
        if off > at:
            blocks.append(("unused", at, off - at))
        blocks.append((name, off, size))
        at = off + size
    if at < total:
        blocks.append(("unused", at, total - at))
    return blocks


def _translate(controller, precision: str, conditions, blocks):
    """(structure, binding, cfg, generated text, Program, root Spec): the real-time entry translated with all it calls."""
    sensor = ForceSensor()
    st = loop_structure(controller.model, controller, sensor, conditions, blocks)
    _refuse_python_only(st, blocks)
    if st.prediction:
        raise InputError(
            "export_c translates the real-time update alone; delay_prediction needs the face's delay line and predictor "
            "(docs/derivation.md §16), which are not exported: drop delay_prediction for the C controller"
        )
    cfg = pack_parameters(st, controller.model, controller, sensor, 0.0, conditions, None, blocks)
    k = PythonBinding.of(st)
    text = realtime_source(st)
    entry_name = "realtime_update_electric" if st.electric else "realtime_update"
    funcs = generated_functions(text, f"the generated real-time update of {st.label}")
    program = Program(PRECISIONS[precision])
    root = program.specialize(funcs[entry_name], _entry_types(k, st, len(cfg), bool(st.electric)))
    return st, k, cfg, text, program, root


def _layout(st, k, cfg, program, root, controller, precision: str, prefix: str, period: float, summary: list) -> Export:
    """What the three files are made of: the sizes, the packed parameters, the translated functions, the comment."""
    specs = program.reachable(root)
    enums, reals, helpers = used_constants(specs)
    real = PRECISIONS[precision].bytes
    return Export(
        prefix=prefix,
        precision=precision,
        n=k.N,
        m=k.M,
        r=k.R,
        p=k.P,
        nstate=k.NSTATE,
        electric=bool(st.electric),
        force_loop=bool(st.force_loop),
        cfg=[float(v) for v in cfg],
        cfg_blocks=_cfg_blocks(st.layout.cfg, len(cfg)),
        state0=[float(v) for v in new_realtime_state(k, controller)],
        functions=[s.lines for s in specs],
        prototypes=[s.prototype for s in specs],
        entry=root.cname,
        enums=enums,
        reals=reals,
        helpers=helpers,
        summary=summary,
        sample_period=period,
        stack_bytes=program.stack_bytes(root) + real * (k.NSTATE + 2 * k.N + 2 * max(k.M, 1) + (3 if st.electric else 2) * k.R),
        literal=PRECISIONS[precision].literal,
    )


def export_case(case, out, *, precision: str = "double", prefix: str = "nh", name=None) -> ExportedController:
    """Export exactly what ``case`` runs (what ``nonholo export-c SCENARIO`` writes): its controller with the case's
    blocks, its controller-side conditions (torque and rate limits, the control period), its certificate and its name.

    See :func:`export_c` for the files, the options and the errors; :meth:`nonholo.Case.export_c` calls this.
    """
    return export_c(
        case.controller,
        out,
        precision=precision,
        prefix=prefix,
        conditions=case.conditions,
        certificate=case.synthesis,
        name=name or case.name,
        blocks=case.blocks,
        scope="case",
    )


def export_c(
    controller,
    out,
    *,
    precision: str = "double",
    prefix: str = "nh",
    conditions=None,
    certificate=None,
    name=None,
    blocks=(),
    scope: str = "controller",
) -> ExportedController:
    """Write ``out/nonholo_controller.{h,c}`` and ``out/README.md``: the controller's real-time update in C99.

    Parameters
    ----------
    controller : CascadedAdaptiveController
        The controller (its model, transform, reference, gains, estimates, adaptation and current loop).
    out : str or Path
        The folder (created; an existing file is refused).
    precision : {'double', 'float'}
        The C type of every real.
    prefix : str
        Prefix of the API's names (``nh_update``, ``NH_NQ`` …).
    conditions : Conditions, optional
        Only the controller side is used (torque and rate limits, the control period).
    certificate : GainCertificate or SynthesisResult, optional
        The LMI certificate of K, summarised in the files' header.
    name : str, optional
        The scenario's name, for the header.
    blocks : tuple of Block
        The case's blocks (their kernels are translated too).
    scope : {'controller', 'case'}
        What the files say they hold: ``'controller'`` the controller alone (with only the conditions and blocks
        given here: a case's blocks, such as a user law at the control hook, cannot be found from its controller),
        ``'case'`` what a case runs (:func:`export_case`).

    Returns
    -------
    ExportedController

    Raises
    ------
    InputError
        A bad precision, prefix or folder.
    ExportError
        A stage without kernels, or a kernel construct outside the C subset (the kernel and the line are named).
    """
    check_options(precision, prefix)
    _check_folder(out, create=False)
    dropped = _plant_side(conditions)
    conditions = controller_conditions(conditions)
    st, k, cfg, text, program, root = _translate(controller, precision, conditions, blocks)
    kernels = sorted(f"{s.label}\n{ast.unparse(s.node)}" for s in program.sources.values())
    digest = hashlib.sha256("\n".join([text, *kernels]).encode()).hexdigest()
    period = 1.0 / conditions.control_rate if conditions is not None and conditions.control_rate else 0.0
    about = {"name": name or "controller", "scope": scope, "digest": digest, "precision": precision, "period": period}
    about |= {"dropped": dropped, "force_loop": bool(st.force_loop), "electric": bool(st.electric)}
    summary = summary_lines(about, controller, conditions, certificate, blocks)
    e = _layout(st, k, cfg, program, root, controller, precision, prefix, period, summary)
    real = PRECISIONS[precision].bytes
    folder = _check_folder(out)
    paths = [folder / f for f in FILES]
    for path, body in zip(paths, (header_text(e), source_text(e), readme_text(e, controller.model, law_title(controller)))):
        atomic_write_text(path, body)
    return ExportedController(folder, *paths, precision, prefix, real * k.NSTATE, e.stack_bytes, digest)
