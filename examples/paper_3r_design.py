"""Reproduce the 3R design study of the paper (Fig. 5, 6 and 8).

GRI and GCI of the 3R along ``a2 + d4 = 0.25 m`` with ``t = sqrt(2) a2``, over the
torus part of Eq. 18 (our reading of the garbled branch condition: ``a2 >= d4`` gives
``r_w = d4/4, c_w = a2``; otherwise ``r_w = a2/4, c_w = d4 + a2/2``).

Run: ``PYTHONPATH=. python examples/paper_3r_design.py [OUT_DIR] [--quick]``
(the same as ``pinclear paper 3r --out OUT_DIR``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pinclear.paper.studies import paper_3r


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "out",
        nargs="?",
        type=Path,
        default=Path("out/paper_3r"),
        metavar="OUT_DIR",
        help="directory for the figures and CSV files (default out/paper_3r)",
    )
    ap.add_argument("--quick", action="store_true", help="coarse grids and fewer samples, for a fast look")
    ap.add_argument(
        "--samples",
        type=int,
        default=None,
        metavar="N",
        help="Monte Carlo samples per pose, a count (default 100000; 20000 with --quick)",
    )
    ap.add_argument(
        "--seed", type=int, default=0, metavar="S", help="random seed, an integer >= 0 (default 0)"
    )
    ap.add_argument(
        "--method", default=None, help="reliability method for p_f: mc, form, sorm, is, exact (default mc)"
    )
    ap.add_argument("--quiet", action="store_true", help="no progress output on stderr")
    args = ap.parse_args()
    return paper_3r.run(args.out, args)


if __name__ == "__main__":
    raise SystemExit(main())
