"""Numbers printed in the paper, kept apart from anything computed.

Reports show them beside ehatrack's results; nothing else reads them as
inputs except where a design is defined "as the paper's" (Table I).
"""

#: Eq. (10): identified model, descending powers of z, Ts = 5 ms.
EQ10_NUM = (-0.03093, 0.3836, -0.2738)
EQ10_DEN = (1.0, -1.887, 1.056, -0.1695)
#: Identification quality quoted in §II.
FIT_PERCENT = 95.48
FPE = 0.0228

#: Table I.
DSMC_Q = 147.0254
DSMC_RHO = 200.0
DSMC_C = (1.0, -1.0082, 0.3284)
LQR_K = (0.6140, -0.4611, 0.0826)
PID_KP, PID_KI, PID_KD = 1.8, 0.03, 0.16

#: Eq. (22): the closed-loop denominator as printed.
EQ22_DEN = (1.0, -1.7022, 0.9009, -0.1404)
#: Eq. (24): factors as printed (rounded zero 11.654).
EQ24_ZEROS = (0.76, 11.654)
#: Eq. (25): numerator of the stable inverse as printed.
EQ25_NUM = (1.0, -0.6798, -0.2405, 0.1350)
#: Eq. (27): gain compensation as printed.
EQ27_GAIN = 0.00881

#: Table II: steady-state errors (mm) per point, paper's point order.
TABLE2_POINTS = (40, 60, 80, 100, 20, 90, 70, 50, 10)
TABLE2 = {
    "DSMC": (-0.0544, 0.0025, 0.0040, -0.0250, -0.0008, 0.0134, -0.0180, 0.0121, 0.0097),
    "LQR": (-0.3076, -0.0949, 0.1988, 0.2574, 0.2524, -0.3372, -0.3103, 0.2264, 0.1460),
    "PID": (-0.4147, -0.2897, 0.4130, 0.1250, 0.0966, -0.7463, -0.2810, 0.6549, 0.3408),
}
#: Table III: RMSE (mm) "for 200 seconds of experiment" (the text also says 100 s).
TABLE3 = {"DSMC": 0.2224, "LQR": 0.4495, "PID": 0.6596}

#: Bench: cylinder bore/rod/stroke (mm), supply (bar), sample time (s).
BENCH = {"bore_mm": 63.0, "rod_mm": 30.0, "stroke_mm": 300.0, "supply_bar": 80.0, "ts": 0.005}
