#!/usr/bin/env python3
"""Time scipy's solve_ivp on the lesson's worked example, for the ratio
against filippov measured in the same run (docs/benchmarks.md).

    pip install numpy scipy
    python3 benches/scipy/lesson.py            # prints one line per case
    cargo bench --bench lesson                 # the filippov side

Cases:
  tanh_rk45_lesson   the lesson's script: RK45, rtol 1e-7, atol 1e-9,
                     max_step 0.01, tanh friction (vs = 0.02)
  tanh_dop853        DOP853, rtol 1e-10, atol 1e-12
Each case is run REPEAT times; the best time is reported with nfev.
"""
import math
import sys
import time

from scipy.integrate import solve_ivp

M, C, K, K3, FC, VS, B, UMAX = 1.0, 0.4, 4.0, 8.0, 0.8, 0.02, 1.0, 1.5
REPEAT = 5


def u(t):
    return 1.2 * math.sin(t) + 0.3 * math.sin(3.0 * t)


def rhs_tanh(t, y):
    """The lesson's dynamics() (without numpy arrays, to give scipy its
    fastest RHS)."""
    x, v = y
    us = min(max(u(t), -UMAX), UMAX)
    return [v, (B * us - K * x - K3 * x**3 - C * v - FC * math.tanh(v / VS)) / M]


def best(f):
    times, out = [], None
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    cases = {
        "tanh_rk45_lesson": lambda: solve_ivp(rhs_tanh, (0, 20), [0.4, 0.0], method="RK45",
                                              max_step=0.01, rtol=1e-7, atol=1e-9).nfev,
        "tanh_dop853": lambda: solve_ivp(rhs_tanh, (0, 20), [0.4, 0.0], method="DOP853",
                                         rtol=1e-10, atol=1e-12).nfev,
    }
    only = sys.argv[1:] or list(cases)
    for name in only:
        t, out = best(cases[name])
        print(f"scipy {name}: best of {REPEAT}: {t * 1e3:.2f} ms, result {out}")


if __name__ == "__main__":
    main()
