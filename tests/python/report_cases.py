"""The four kinds of diagnosis report the report page is tested on (tests/python/test_report.py
and test_report_browser.py), each a blind truth of tests/python/blind.py on the cube with loads
away from the joint, made once per test session:

- ``identified``: a member's modulus off (element 2), named and identified;
- ``partly_explained``: a detailed (shell-like) joint, outside the library without its
  ``joint_region`` family, partly explained by a joint offset;
- ``cluster``: a global load scale, which the cube's single section's stiffness factor mimics
  exactly (the verdict's cluster holds both);
- ``no_gap``: no hidden effect, no gap detected."""

import functools

import blind
import flexjoint as fj
import numpy as np

NOMINAL = fj.example("cube").with_load_layout("away", cases=20, seed=1)

# kind: (truth class, truth rng seed, measurement seed, extra diagnose options)
CASES = {
    "identified": ("member_stiffness_error", 3, 5, {}),
    # Without the joint-region family, which identifies this truth outright
    # (tests/python/test_joint_region.py): the partly explained page needs an effect outside the library.
    "partly_explained": ("detailed_joint", 1, 11,
                         {"max_steps": 1, "families": [f for f in fj.EFFECT_FAMILIES if f != "joint_region"]}),
    "cluster": ("load_scale", 7, 11, {}),
    "no_gap": ("none", 1, 11, {}),
}


@functools.cache
def case(kind: str):
    """(truth, measurements, report) of one kind."""
    cls, rng_seed, seed, kw = CASES[kind]
    truth = blind.make_truth(NOMINAL, cls, np.random.default_rng(rng_seed))
    meas = blind.measure(NOMINAL, truth, seed)
    return truth, meas, fj.diagnose(NOMINAL, meas, draws=300, seed=seed, **kw)
