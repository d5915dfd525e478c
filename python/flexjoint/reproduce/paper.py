"""The paper's printed results (sections VI and VII), as printed; ids of the ledger."""


CUBE_TRUTH = 1.0e4  # N*m, every spring of J7
CAR_TRUTH = 1.15e5  # N*m, every spring of J1
NAMES9 = ["kx12", "ky12", "kz12", "kx23", "ky23", "kz23", "kx31", "ky31", "kz31"]

# Table 2 (cube; values in 1e4 N*m, std in % of the estimate)
PAPER_T2_DET = [1.2562, 0.9663, 0.9775, 0.9726, 1.3021, 1.1297, 0.9514, 0.9370, 0.9662]
PAPER_T2_PROB = [1.0097, 1.0112, 1.0147, 0.9982, 1.0076, 0.9978, 0.9937, 0.9945, 1.0184]
PAPER_T2_STD = [0.67, 0.60, 0.48, 1.22, 0.99, 0.61, 1.02, 0.41, 0.79]
PAPER_FIG4 = {"combined": 4, "newton": 9}  # iterations to convergence (text of section VI-A)

# Table 4 (car, 5 load cases; values in 1e5 N*m, std in % of the actual value)
PAPER_T4_JOINT = [1.0644, 1.1628, 1.1423, 1.2184, 1.1663, 1.1553, 1.2624, 1.1426, 1.1423]
PAPER_T4_JOINT_STD = [2.50, 2.77, 3.69, 3.99, 3.16, 2.27, 6.42, 1.47, 4.28]
PAPER_T4_AWAY = [1.1892, 1.1712, 1.1782, 1.1596, 1.1783, 1.1365, 1.1198, 1.1407, 1.1876]
PAPER_T4_AWAY_STD = [2.09, 2.42, 3.82, 3.33, 2.81, 2.07, 5.30, 1.30, 3.94]
# Table 5 (car, away sensors; std in % of the actual value) for 5, 8, 10, 15, 20 load cases
PAPER_T5_CASES = [5, 8, 10, 15, 20]
PAPER_T5 = [
    [2.09, 1.61, 1.28, 0.61, 0.47],
    [2.42, 1.94, 1.58, 0.88, 0.56],
    [3.82, 2.97, 2.17, 1.13, 0.68],
    [3.33, 2.33, 1.85, 1.08, 0.64],
    [2.81, 1.98, 1.43, 0.92, 0.55],
    [2.07, 1.57, 1.23, 0.54, 0.41],
    [5.30, 3.79, 2.33, 2.00, 1.23],
    [1.30, 0.88, 0.63, 0.51, 0.37],
    [3.94, 3.12, 1.79, 1.45, 1.07],
]

# Table 6 as printed (N*m), upper triangle row-major k11..k66 of the reduced 6x6 joint matrix
# (branch 3 clamped).
EXACT = [0.6098e7, -0.7255e6, -0.7805e5, 0.2627e5, -0.1502e6, 0.2830e7, 0.6098e7, 0.7805e5, -0.2551e5,
         0.1374e5, -0.1502e6, 0.3122e6, -0.1530e4, -0.2551e5, 0.2627e5, 0.3122e6, 0.7805e5, 0.7805e5,
         0.6098e7, -0.7255e6, 0.6098e7]
COUPLED = [0.6093e7, -0.7237e6, -0.7896e5, 0.3134e5, -0.1431e6, 0.2812e7, 0.6240e7, 0.7428e5, -0.4054e5,
           0.7228e5, -0.1295e6, 0.3108e6, -0.9172e3, -0.2547e5, 0.1992e5, 0.3009e6, 0.8608e5, 0.7609e5,
           0.6006e7, -0.6980e6, 0.6032e7]
UNCOUPLED = [0.166e7, 0, 0, -0.4847e6, 0, 0, 0.3281e7, 0, 0, -0.7254e6, 0, 0.4401e6, 0, 0, -0.1941e6,
             0.1328e7, 0, 0, 0.2553e7, 0, 0.2063e7]
# Section VII energies as printed (N*m): joint level (MDSE of the two estimated models) and
# assembly level (cube with the coupled / uncoupled / infinitely flexible joint).
PAPER_JOINT_E = {"complex": 0.3358e-5, "simple": 0.0808e-5}
PAPER_ASSEMBLY_E = {"complex": 0.6154e-4, "simple": 0.5928e-4, "flexible": 0.6743e-4}
