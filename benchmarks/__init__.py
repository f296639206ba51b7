"""intentdemo's benchmark suite (``python -m intentdemo.benchmarks`` or ``intentdemo bench``): see suite.py."""
