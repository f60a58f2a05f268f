#!/usr/bin/env python3
"""Writes random circuits in the project's segment format (assets/handling-circuit.json):
straights of 80-1200 m (one in five 20-80 m) and corners of 15-250 m radius turning 20-200
degrees, each entered and left over a clothoid, laps of about 2.5-7 km. Seeded, so a circuit
is reproducible from its seed; new seeds give circuits no strategy was looked at on
(docs/controller.md, "The promise, and where it holds"). The model is longitudinal: only the
curvature along the lap matters, so the centre line need not close.

usage: scripts/random-circuits.py OUTDIR [--seed N] [--count N]
"""
import argparse
import json
import math
import pathlib
import random


def random_circuit(rng: random.Random) -> list[dict]:
    target_m = rng.uniform(2500.0, 7000.0)
    segments, length = [], 0.0
    while length < target_m:
        straight = rng.uniform(80.0, 1200.0) if rng.random() < 0.8 else rng.uniform(20.0, 80.0)
        radius = math.exp(rng.uniform(math.log(15.0), math.log(250.0)))
        turn = math.radians(rng.uniform(20.0, 200.0))
        curvature = rng.choice((-1.0, 1.0)) / radius
        transition = min(rng.uniform(10.0, 60.0), 0.5 * radius * turn)
        arc = max(radius * turn - transition, 1.0)
        for piece in (
            {"L": straight, "k0": 0.0, "k1": 0.0},
            {"L": transition, "k0": 0.0, "k1": curvature},
            {"L": arc, "k0": curvature, "k1": curvature},
            {"L": transition, "k0": curvature, "k1": 0.0},
        ):
            segments.append(piece)
            length += piece["L"]
    return segments


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("outdir", type=pathlib.Path)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--count", type=int, default=4)
    args = parser.parse_args()
    args.outdir.mkdir(parents=True, exist_ok=True)
    for index in range(args.count):
        seed = args.seed + index
        segments = random_circuit(random.Random(seed))
        name = f"random-{seed}"
        length = sum(s["L"] for s in segments)
        circuit = {
            "name": name,
            "description": f"Random circuit of seed {seed}, {length:.0f} m (scripts/random-circuits.py)",
            "segments": segments,
        }
        path = args.outdir / f"{name}.json"
        path.write_text(json.dumps(circuit, indent=1) + "\n")
        print(f"{path} ({length:.0f} m, {len(segments)} segments)")


if __name__ == "__main__":
    main()
