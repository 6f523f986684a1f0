"""Long runs of the friction adaptation (issue 23): do the friction estimates reach the true coefficients?

``python benchmarks/friction_identification.py`` runs ``scenarios/realistic-identification.toml`` (realistic.toml's
robot: 100 Hz, 5 ms delay, odometry noise, 0.8 N·m limits, friction 1e-4 N·m·s/rad and 2 mN·m) and the variants that
isolate why the estimates missed before (docs/real_robot.md §4), one setting changed each, and prints for each the
worst relative estimate error at the end and over the second half (t ≥ 300 s) and the per-parameter errors.
About 3 s a run once compiled.  Measured (600 s):

    realistic-identification                     end  7.4 %, after 300 s 13.6 %
    composite_bandwidth = 5 (the default)        end 54.3 %, after 300 s 63.4 %
    variation_rate = 0.5 (identification.toml)   end 36.5 %, after 300 s 38.4 %
    friction_adaptation = [1e6, 1e4]             end 13.0 %, after 300 s 14.9 %
    no noise, composite_bandwidth = 5            end  6.7 %, after 300 s  7.1 %
    no noise, bandwidth 5, variation_rate 0.5    end  7.0 %, after 300 s 21.0 % (m̂ swings 0.10-0.74 kg)
"""

from __future__ import annotations

import warnings

import numpy as np

import nonholo
from nonholo.scenarios import find_scenario, load_scenario

#: m, I0, F_v (right, left), F_c (right, left) of the scenario's plant and conditions.
TRUE = np.array([0.5, 0.5, 1e-4, 1e-4, 2e-3, 2e-3])
NO_NOISE = {"conditions.noise_q_std": 0.0, "conditions.noise_dq_std": 0.0}
VARIANTS = (
    ("realistic-identification", {}),
    ("composite_bandwidth = 5 (the default)", {"controller.composite_bandwidth": 5.0}),
    ("variation_rate = 0.5 (identification.toml)", {"reference.variation_rate": 0.5}),
    ("friction_adaptation = [1e6, 1e4]", {"adaptation.friction_adaptation": [1e6, 1e4]}),
    ("no noise, composite_bandwidth = 5", {"controller.composite_bandwidth": 5.0, **NO_NOISE}),
    ("no noise, bandwidth 5, variation_rate 0.5", {"controller.composite_bandwidth": 5.0, "reference.variation_rate": 0.5, **NO_NOISE}),
)


def run() -> list[dict]:
    """One row per variant: its label, the worst relative error at the end and after 300 s, the errors by name."""
    rows = []
    for label, overrides in VARIANTS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
            sc = load_scenario(find_scenario("realistic-identification"), overrides=overrides)
            res = nonholo.simulate(sc.case, **{**sc.simulate_options, "backend": "compiled"})
        worst = (np.abs(res.beta_hat - TRUE) / TRUE).max(axis=1)
        rows.append(
            {
                "setting": label,
                "end": float(worst[-1]),
                "after_300s": float(worst[res.t >= 300.0].max()),
                "errors": res.metrics()["estimate_errors"],
            }
        )
    return rows


if __name__ == "__main__":
    for row in run():
        errors = ", ".join(f"{k} {100 * v:.1f} %" for k, v in row["errors"].items())
        print(f"{row['setting']:<44} end {100 * row['end']:4.1f} %, after 300 s {100 * row['after_300s']:4.1f} %  ({errors})")
