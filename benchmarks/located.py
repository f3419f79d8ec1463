"""The located envelope gear's cost: ``PYTHONPATH=src python benchmarks/located.py``.

One trajectory of the paper preset with the envelope gear ($E settings: travel 1 m,
Cc = 2e3 N s/m) at omega = 4.1 rad/s, 20 periods at the default step, rk4_event, one
core, best of 3, the trajectory alone and with its 8 x 8 tangent (the flow map of the
periodic-orbit tools): ``envelope`` (transitions on the step grid) against
``envelope_located`` (transitions located as events), in this process. Also the events
each takes per period. The first call compiles the kernels if they are not cached."""

import time
import warnings

import numpy as np

import heavyhaul as hh
from heavyhaul.analysis import periodic as po

E = {"buffer.travel": 1.0, "Cc": 2e3, "omega": 4.1}
PERIODS = 20


def best(model, tangent):
    S = po.Setup(hh.Model.from_params(model))
    z = S.start()
    S.run(z, 1, tangent=tangent)  # compiled or loaded
    times, fl = [], None
    for _ in range(3):
        t0 = time.perf_counter()
        fl = S.run(z, PERIODS, tangent=tangent)[0]
        times.append(time.perf_counter() - t0)
    return min(times), fl.events / PERIODS, S.nper


def main():
    warnings.simplefilter("ignore")
    print(f"envelope gear ($E, omega = 4.1), {PERIODS} periods, rk4_event, one core, best of 3")
    print(f"{'run':<12}{'gear_model':<19}{'steps/period':>13}{'events/period':>15}"
          f"{'time':>9}{'vs envelope':>13}")
    for tangent in (False, True):
        base = None
        for gm in ("envelope", "envelope_located"):
            s, ev, nper = best(hh.preset("paper", gear_model=gm, **E), tangent)
            base = base or s
            print(f"{'tangent' if tangent else 'trajectory':<12}{gm:<19}{nper:>13}"
                  f"{ev:>15.1f}{s:>8.2f}s{s / base:>12.2f}x")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
