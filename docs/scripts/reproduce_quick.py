"""Numbers for docs/reproduction.md: Table 2 (cube), Fig. 4 (iterations), Tables 4-5 (car).
Run: python docs/scripts/reproduce_quick.py"""

import numpy as np

import flexjoint as fj

PAPER_T2 = [1.0097, 1.0112, 1.0147, 0.9982, 1.0076, 0.9978, 0.9937, 0.9945, 1.0184]
PAPER_T2_STD = [0.67, 0.60, 0.48, 1.22, 0.99, 0.61, 1.02, 0.41, 0.79]

cube = fj.example("cube")
names = cube.joint_parameter_names(0)
for ncase in (10, 20):
    meas = fj.simulate(cube, "joint", seed=1, cases=ncase)
    r = fj.identify(cube, meas, initial=[1.5 * k for k in cube.nominal_parameters()])
    print(f"\n### Table 2, cube, {ncase} load cases, 5% noise, seed 1 (ours) vs paper")
    print("| parameter | ours value (1e4 N m) | ours std % | paper value | paper std % |")
    print("|---|---|---|---|---|")
    for i, n in enumerate(names):
        print(f"| {n} | {r['values'][i] / 1e4:.4f} | {100 * r['std'][i] / r['values'][i]:.2f} | "
              f"{PAPER_T2[i]:.4f} | {PAPER_T2_STD[i]:.2f} |")
    print(f"chi2 {r['chi2']:.1f} on {r['dof']} dof")

print("\n### Fig. 4: iterations to convergence from 1.5 x truth (cube, 10 cases), seeds 1-10")
its = {"combined": [], "newton": []}
for seed in range(1, 11):
    meas = fj.simulate(cube, "joint", seed=seed, cases=10)
    for sch in its:
        r = fj.identify(cube, meas, initial=[1.5 * k for k in cube.nominal_parameters()], schedule=sch)
        its[sch].append(r["iterations"])
for sch, v in its.items():
    print(f"{sch}: {v} (mean {np.mean(v):.1f})")

car = fj.example("car")
print("\n### Tables 4-5, car (std % of the true 1.15e5), seed 1")
print("| parameter | joint only, 5 cases | away, 5 | away, 8 | away, 10 | away, 15 | away, 20 |")
print("|---|---|---|---|---|---|---|")
cols = []
for sens, n in [("joint", 5), ("away", 5), ("away", 8), ("away", 10), ("away", 15), ("away", 20)]:
    r = fj.identify(car, fj.simulate(car, sens, seed=1, cases=n))
    cols.append([f"{r['values'][i] / 1e5:.4f} ({100 * r['std'][i] / 1.15e5:.2f})" for i in range(9)])
for i, n in enumerate(car.joint_parameter_names(0)):
    print(f"| {n} | " + " | ".join(c[i] for c in cols) + " |")
