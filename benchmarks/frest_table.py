"""The frequency response estimate against the at-rest linear model (not a test).

Run from the repository root::

    python benchmarks/frest_table.py                     # RISE-TAS and PID-CC, 30 deg
    python benchmarks/frest_table.py --quick             # 10 mV at the hold only

For each controller, injection peak and setting (at the hold, in motion) it
prints, on the common loop at 30 deg, one line per excited frequency: the
estimated and the linear gain [dB] and phase [deg], the coherence and the
differences. Under the lines it prints the margins of both, the rod speed
peak against the seal friction's smoothing width, the angles the record
spans, and the wall time of the estimate. The first estimate of a process
also compiles the injection wrapper of its controller's law (about 8 s);
``runtime`` at the end repeats one estimate in the same process, warm.
"""

import argparse
import math
import time

from erectctl.analysis import estimate_frequency_response

ANGLE = math.radians(30.0)


def _fmt(v, spec):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else \
        format(v, spec)


def table(controller, amplitude, motion):
    est = estimate_frequency_response(controller, angle=ANGLE, loop="common",
                                      amplitude=amplitude, motion=motion)
    where = "in motion" if motion else "at the hold"
    print(f"\n### {controller}, {amplitude:g} V peak, 30 deg {where}, common loop\n")
    print("| w [rad/s] | est [dB] | lin [dB] | est [deg] | lin [deg] | coherence | "
          "dG [dB] | dP [deg] |")
    print("|---|---|---|---|---|---|---|---|")
    for row in zip(est.frequencies, est.gain_db, est.linear_gain_db, est.phase_deg,
                   est.linear_phase_deg, est.coherence, est.gain_error_db,
                   est.phase_error_deg):
        w, g, gl, p, pl, c, dg, dp = row
        print(f"| {w:.0f} | {g:.2f} | {gl:.2f} | {p:.1f} | {pl:.1f} | {c:.4f} | "
              f"{dg:.2f} | {dp:.1f} |")
    for label, m in (("estimate", est.margins), ("linear, same lines",
                                                  est.linear_margins_on_lines),
                     ("linear (margins)", est.linear_margins)):
        print(f"\n{label}: GM {_fmt(m['gain_margin_db'], '.2f')} dB, "
              f"PM {_fmt(m['phase_margin_deg'], '.2f')} deg at "
              f"{_fmt(m['gain_crossover'], '.1f')} rad/s, phase crossover "
              f"{_fmt(m['phase_crossover'], '.1f')} rad/s", end="")
    print(f"\n\nrod speed peak {est.rod_speed_peak:.3g} m/s (eps_v = "
          f"{est.smoothing_widths['eps_v']:g} m/s); record {est.window[0]:.2f}-"
          f"{est.window[1]:.2f} s over {est.angle_range_deg[0]:.4f}-"
          f"{est.angle_range_deg[1]:.4f} deg; probe's u peak {est.u_peak:.3g} V; "
          f"{est.transient} transient periods; wall {est.wall_time:.1f} s")
    return est


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="only the 10 mV (default) estimates at the hold")
    args = parser.parse_args()
    settings = [(1e-2, False)] if args.quick else [(1e-3, False), (1e-2, False), (0.1, False),
                                                   (1e-2, True), (0.1, True)]
    for controller in ("RISE-TAS", "PID-CC"):
        for amplitude, motion in settings:
            table(controller, amplitude, motion)
    if not args.quick:
        table("RISE-TAS", 1.0, False)
    start = time.perf_counter()
    estimate_frequency_response("RISE-TAS", angle=ANGLE, loop="common")
    print(f"\nruntime: one warm estimate (RISE-TAS, 30 deg, common, defaults) "
          f"{time.perf_counter() - start:.1f} s: two simulations (probed and baseline) and "
          f"the linear margins")


if __name__ == "__main__":
    main()
