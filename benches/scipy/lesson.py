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
  ideal_events       ideal Coulomb friction, event-driven by hand with
                     solve_ivp's terminal events, RK45 at rtol 1e-8,
                     atol 1e-10 (result: x(20), nfev, events); compare
                     `cargo run --release -- simulate lesson --rtol 1e-8
                     --atol 1e-10 --stats`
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


def applied(t, x):
    """Every force on the block but friction (the lesson's input never
    reaches umax, so no saturation events are needed)."""
    us = min(max(u(t), -UMAX), UMAX)
    return B * us - K * x - K3 * x**3


def ideal_events(rtol=1e-8, atol=1e-10, t_end=20.0):
    """Ideal Coulomb friction (Fs = Fc) event-driven with scipy, the way a
    careful scipy user writes it: slip phases with the sign frozen end at
    v = 0 (terminal event); there the block sticks if |F| <= Fc, else
    reverses; stick phases end when |F(t, x)| reaches Fc (a second event;
    max_step 0.05 so the event function of t is resolved)."""
    t, x, v, nfev, events = 0.0, 0.4, 0.0, 0, 0
    while t < t_end:
        f = applied(t, x)
        if v == 0.0 and abs(f) <= FC:
            ev = lambda s, yy: abs(applied(s, x)) - FC
            ev.terminal, ev.direction = True, 1
            sol = solve_ivp(lambda s, yy: [0.0, 0.0], (t, t_end), [x, 0.0], events=ev,
                            rtol=rtol, atol=atol, max_step=0.05)
            nfev += sol.nfev
            if sol.status != 1:
                return x, nfev, events
            t = sol.t_events[0][0]
            events += 1
            f = applied(t, x)
        s = math.copysign(1.0, v) if v != 0.0 else math.copysign(1.0, f)
        fun = lambda tt, yy: [yy[1], (applied(tt, yy[0]) - C * yy[1] - FC * s) / M]
        ev = lambda tt, yy: yy[1]
        ev.terminal, ev.direction = True, -s
        sol = solve_ivp(fun, (t, t_end), [x, v], events=ev, rtol=rtol, atol=atol)
        nfev += sol.nfev
        if sol.status != 1:
            return sol.y[0, -1], nfev, events
        t = sol.t_events[0][0]
        x, v = sol.y_events[0][0][0], 0.0
        events += 1
    return x, nfev, events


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
        "ideal_events": lambda: ideal_events(),
    }
    only = sys.argv[1:] or list(cases)
    for name in only:
        t, out = best(cases[name])
        print(f"scipy {name}: best of {REPEAT}: {t * 1e3:.2f} ms, result {out}")


if __name__ == "__main__":
    main()
