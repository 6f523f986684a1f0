"""The closed loop as kernels: one text of every law, plant and integrator step, run as Python and inlined into
the compiled core (docs/architecture.md).  The modules are imported by name; this package exports nothing."""
