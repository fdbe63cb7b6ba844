"""The soak (issue 28 item 6): python scripts/soak.py --minutes 20 (after make setup).

A live data-collection session with faults injected in turn; guide_eval.soak says what
it checks. Writes docs/results/soak.md and ends with one JSON line.
"""

from guide_eval.soak import main

if __name__ == '__main__':
    main()
