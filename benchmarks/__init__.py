"""intentdemo's benchmark suite (``python -m benchmarks`` or ``intentdemo bench``): see suite.py."""
