"""Reproduce the paper's Fig. 6 and Experiments I-III; same as ``jerkadm reproduce``.

python scripts/reproduce_paper.py [--out DIR] [--seed N]
"""

import sys

from agents.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", *sys.argv[1:]]))
