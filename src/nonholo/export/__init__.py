"""The controller as dependency-free C99, generated from the kernels the Python and numba paths run (docs/export_c.md).

:func:`export_c` translates the generated real-time update (:func:`nonholo.compiled.emit.realtime_source`) and every
kernel it calls (:mod:`.c_program`, :mod:`.c_stmt`, :mod:`.c_expr`, :mod:`.c_types`) and writes the header, the
source and a README (:mod:`.c_files`, :mod:`.c_readme`).
"""

from .api import FILES, ExportedController, controller_conditions, export_c, export_case

__all__ = ["FILES", "ExportedController", "controller_conditions", "export_c", "export_case"]
