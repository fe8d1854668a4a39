#!/usr/bin/env python3
"""Reference trace of the lesson's worked example (tanh friction model).

    m x'' + c x' + k x + k3 x^3 + Fc tanh(x'/vs) = b sat(u(t); umax)
    u(t) = 1.2 sin t + 0.3 sin 3t,  x(0) = 0.4, x'(0) = 0,  t in [0, 20]

Integrated with scipy's solve_ivp (DOP853, rtol 1e-10, atol 1e-12), dense
output sampled on the 0.005 grid, written as `t,x,xdot` with 17 significant
digits. Regenerate with

    pip install numpy scipy
    python3 scripts/reference/lesson_tanh.py tests/data/lesson_tanh_scipy_dop853.csv
"""
import csv
import math
import sys

import numpy as np
import scipy
from scipy.integrate import solve_ivp

M, C, K, K3, FC, VS, B, UMAX = 1.0, 0.4, 4.0, 8.0, 0.8, 0.02, 1.0, 1.5


def u(t):
    return 1.2 * math.sin(t) + 0.3 * math.sin(3.0 * t)


def rhs(t, x):
    pos, vel = x
    us = min(max(u(t), -UMAX), UMAX)
    spring = K * pos + K3 * pos**3
    fric = C * vel + FC * math.tanh(vel / VS)
    return [vel, (B * us - spring - fric) / M]


def main(path):
    n = 4000
    grid = np.array([i * 0.005 for i in range(n + 1)])
    grid[-1] = 20.0
    sol = solve_ivp(rhs, (0.0, 20.0), [0.4, 0.0], method="DOP853",
                    rtol=1e-10, atol=1e-12, dense_output=True)
    assert sol.success, sol.message
    y = sol.sol(grid)
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["t", "x", "xdot"])
        for i, t in enumerate(grid):
            w.writerow([repr(float(t)), repr(float(y[0, i])), repr(float(y[1, i]))])
    print(f"scipy {scipy.__version__}: nfev={sol.nfev} steps={len(sol.t) - 1} -> {path}",
          file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "lesson_tanh_scipy_dop853.csv")
