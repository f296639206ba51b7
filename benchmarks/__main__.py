"""``python -m intentdemo.benchmarks``: the timing suite's command line (:func:`.suite.main`)."""

import sys

from .suite import main

if __name__ == "__main__":     # importing the module (the docs' autosummary does) runs nothing
    sys.exit(main())
