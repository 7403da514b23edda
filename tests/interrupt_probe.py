"""Timed Ctrl-C inside fmi2DoStep (run as a script by tests/test_interrupts.py).

One instance of the FMU steps to ``K0`` and stores its state; each trial sets that state back,
arms a one-shot timer (SIGALRM, whose handler raises KeyboardInterrupt as Ctrl-C does) at a random
point within about one step's duration, and calls fmi2DoStep. Then it classifies what happened:

- ``fired``: the timer went off during the trial;
- ``raised``: a KeyboardInterrupt reached this script (the host);
- ``lost``: the instance refuses fmi2GetReal (its state was lost, it said so);
- ``wrong``: it went on to a result other than the uninterrupted one (or stayed unusable after
  a stored state was set back).

Prints one JSON line of counts. Usage: ``python interrupt_probe.py FMU TRIALS SEED``.
"""

from __future__ import annotations

import contextlib
import json
import math
import random
import signal
import sys
import time

from fmpy.fmi1 import FMICallException

from ehss.cosim.fmu_instance import Instance

H = 1e-3
K0 = 20


def inputs(name: str, t: float) -> dict[str, float]:
    if name == "EhssPlant":
        return {"u": 2.0 * math.sin(2 * math.pi * t)}
    return {"theta": 0.2 * (1 - math.cos(2 * t)), "p_L": 1e6 * math.sin(3 * t)}


def prepare(path: str, model: str) -> tuple[Instance, object, list[float], float, list[str]]:
    """A fresh instance stepped to K0, its stored state there, the outputs one step later and
    that step's duration."""
    fmu = Instance(path)
    outputs = [v.name for v in fmu.md.modelVariables if v.causality == "output"]
    fmu.initialize()
    for k in range(K0):
        fmu.set(**inputs(model, k * H))
        fmu.fmu.doStep(k * H, H)
    saved = fmu.fmu.getFMUstate()
    fmu.set(**inputs(model, K0 * H))
    start = time.perf_counter()
    fmu.fmu.doStep(K0 * H, H)
    duration = time.perf_counter() - start
    return fmu, saved, fmu.get(*outputs), duration, outputs


def main(path: str, trials: int, seed: int) -> dict[str, int]:
    rng = random.Random(seed)
    counts = {"trials": trials, "fired": 0, "raised": 0, "lost": 0, "dead": 0, "wrong": 0}
    fired = [False]

    def alarm(signum: int, frame: object) -> None:
        fired[0] = True
        raise KeyboardInterrupt

    signal.signal(signal.SIGALRM, alarm)
    # Ctrl-C live, as in a terminal: a background job of a non-interactive shell starts with
    # SIGINT ignored, and then PyErr_SetInterrupt, which passes the interrupt on, does nothing
    signal.signal(signal.SIGINT, signal.default_int_handler)
    model = path.rsplit("/", 1)[-1].removesuffix(".fmu")
    fmu, saved, expected, duration, outputs = prepare(path, model)
    for _ in range(trials):
        fmu.fmu.setFMUstate(saved)
        fmu.set(**inputs(model, K0 * H))
        fired[0] = False
        try:
            signal.setitimer(signal.ITIMER_REAL, rng.uniform(1e-6, 1.5 * duration))
            with contextlib.suppress(FMICallException):  # fmi2Error: classified below
                fmu.fmu.doStep(K0 * H, H)
            signal.setitimer(signal.ITIMER_REAL, 0.0)
        except KeyboardInterrupt:
            counts["raised"] += 1
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        counts["fired"] += fired[0]
        try:
            got = fmu.get(*outputs)
        except FMICallException:  # refused: its state is lost
            counts["lost"] += 1
            try:
                fmu.fmu.setFMUstate(saved)  # a stored state makes it usable again
            except FMICallException:  # or the instance is dead (pythonfmu's fmi2Fatal)
                counts["dead"] += 1
                with contextlib.suppress(FMICallException):
                    fmu.close()  # its fmi2Terminate is refused too
                fmu, saved, expected, duration, outputs = prepare(path, model)
                continue
            fmu.set(**inputs(model, K0 * H))
            fmu.fmu.doStep(K0 * H, H)
            counts["wrong"] += fmu.get(*outputs) != expected
            continue
        try:  # usable: the step either completed, or it never started
            fmu.fmu.doStep((K0 + 1) * H, H)
        except FMICallException:
            fmu.fmu.doStep(K0 * H, H)
            got = fmu.get(*outputs)
        counts["wrong"] += got != expected
    fmu.close()
    return counts


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))))
