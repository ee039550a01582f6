"""``python -m axxb_cv.association HAND EYE ...``: the ``axxb-realign`` command (:mod:`axxb_cv.association._cli`)."""
import sys

from ._cli import main

if __name__ == "__main__":
    sys.exit(main())
