"""``python -m axxb_cv.association HAND EYE ...``: the ``axxb-realign`` command (:mod:`axxb_cv.association.cli`)."""
import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
