"""Regenerates reference/one_lap_plp.csv: one PLP lap through the FMUs, every second.

    python tests/fmpy/regenerate_reference.py   (after `cargo build --release`)
"""

import csv
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
from test_coupled import COLUMNS, REFERENCE, master_csv  # noqa: E402

with tempfile.TemporaryDirectory() as tmp:
    fmus = Path(tmp) / "fmus"
    subprocess.run([str(ROOT / "target" / "release" / "derating"), "export", "--out", str(fmus)], check=True, stdout=subprocess.DEVNULL)
    rows = master_csv(fmus, Path(tmp) / "out", 1)[::100]
with open(REFERENCE, "w", newline="") as f:
    writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
print(f"wrote {len(rows)} rows to {REFERENCE}")
