"""The long run of the project's seeded fuzz of the public API (tests/fuzz.py; issue 17).

    python bench/fuzz.py                      # 100 seeds × 1000 calls, default profile → bench/results/fuzz.json
    python bench/fuzz.py --seeds 0:20 --calls 300 --profile extreme --json bench/results/fuzz_extreme.json

Each seed runs in its own subprocess (a crash or a hang is reported as such, with the call it
happened in); the table and totals are printed, and the exit status is non-zero on any failure.
The figures go into bench/RESULTS.md ("Fuzz"). Run it with ``nice -n 10`` beside other work: it
is one process at a time, ~30 min on the project's 2-core machine.
"""

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests import fuzz  # noqa: E402

DEFAULTS = {"--seeds": "0:100", "--calls": "1000", "--json": str(ROOT / "bench" / "results" / "fuzz.json")}


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    for flag, value in DEFAULTS.items():
        if flag not in argv:
            argv += [flag, value]
    return fuzz.main(argv)


if __name__ == "__main__":
    sys.exit(main())
