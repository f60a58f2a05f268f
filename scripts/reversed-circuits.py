#!/usr/bin/env python3
"""Writes TUMFTM circuits driven the other way round: the centre line's points in reverse
order, the right and left track widths swapped. Their speed profiles are new to the
strategies (braking zones become accelerations), which makes them a check of the promise on
circuits it was not looked at on (docs/controller.md, "The promise, and where it holds").

usage: scripts/reversed-circuits.py OUTDIR CIRCUIT.csv...
"""
import pathlib
import sys


def reversed_circuit(text: str) -> str:
    comments = [line for line in text.splitlines() if line.startswith("#")]
    points = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    rows = []
    for line in reversed(points):
        x, y, width_right, width_left = (field.strip() for field in line.split(","))
        rows.append(",".join((x, y, width_left, width_right)))
    return "\n".join(comments + rows) + "\n"


def main() -> None:
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out = pathlib.Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for name in sys.argv[2:]:
        source = pathlib.Path(name)
        target = out / f"{source.stem}-reversed.csv"
        target.write_text(reversed_circuit(source.read_text()))
        print(target)


if __name__ == "__main__":
    main()
