"""Long runs of the friction adaptation (issue 23): do the friction estimates reach the true coefficients?

Not part of the test suite (minutes on 2 cores); ``python benchmarks/friction_identification.py [t_final]``
prints, for each setting, the final position error and the relative estimate errors of the exciting-circle
run with friction and composite adaptation (docs/derivation.md §13, docs/real_robot.md §4).  Measured at
300 s: friction 5e-4 N·m·s/rad, 5 mN·m, continuous, no noise: F_v 4 %, 4 %, F_c 17 %, 12 %; the friction of
realistic.toml (1e-4, 2 mN·m): 27 %, 27 %, 42 %, 32 %.
"""

from __future__ import annotations

import sys
import warnings

import nonholo
from nonholo import Conditions
from nonholo.cases.paper import paper_case

#: (label, friction_viscous N·m·s/rad, friction_coulomb N·m)
SETTINGS = (("issue friction", 5e-4, 5e-3), ("realistic friction", 1e-4, 2e-3))


def run(t_final: float = 300.0) -> list[dict]:
    """One row per setting: its label, the final position error (m) and the relative estimate errors."""
    rows = []
    for label, fv, fc in SETTINGS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
            case = paper_case(
                conditions=Conditions(friction_viscous=fv, friction_coulomb=fc),
                adapt_friction=True,
                composite=True,
                reference="exciting",
                t_final=t_final,
            )
        m = nonholo.simulate(case, backend="compiled").metrics()
        rows.append({"setting": label, "final_position_error": m["final_position_error"], "errors": m["estimate_errors"]})
    return rows


if __name__ == "__main__":
    for row in run(float(sys.argv[1]) if len(sys.argv) > 1 else 300.0):
        errors = ", ".join(f"{k} {100 * v:.1f} %" for k, v in row["errors"].items())
        print(f"{row['setting']}: final position error {row['final_position_error']:.2e} m; {errors}")
