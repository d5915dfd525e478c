"""Time the exact stage of the diagnosis on the case of benches/diagnose.rs, from Python:
the car with member 21 at 0.75 E and G, `away` sensors, 20 load cases, seed 1; 200 draws, no
leave-one-out; screening only (max_steps=0) and with one exact adaptation step (max_steps=1),
best of 3 each. docs/diagnosis.md ("Fourth pass") quotes it.

    python docs/scripts/car_exact_stage.py LABEL
"""

from __future__ import annotations

import json
import sys
import time

import flexjoint as fj


def main(label: str) -> None:
    nominal = fj.example("car")
    d = json.loads(nominal.to_json())
    weak = dict(d["sections"][0], id="weak")
    weak["E"] *= 0.75
    weak["G"] *= 0.75
    d["sections"].append(weak)
    d["elements"][20]["section"] = "weak"
    meas = fj.simulate(fj.Model.from_json(json.dumps(d)), "away", seed=1, cases=20)

    def best(max_steps: int):
        times, rep = [], None
        for _ in range(3):
            t = time.perf_counter()
            rep = fj.diagnose(nominal, meas, draws=200, loo=False, max_steps=max_steps)
            times.append(time.perf_counter() - t)
        return min(times), rep

    screen, _ = best(0)
    full, rep = best(1)
    print(f"{label}: screening {screen:.3f} s, with the exact stage {full:.3f} s, exact stage "
          f"{full - screen:.3f} s, {len(rep['refits'])} refits, verdict {rep['verdict']['effect']} "
          f"at {rep['verdict']['location']}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "flexjoint")
