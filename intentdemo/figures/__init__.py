"""Every figure, drawn from data handed to it (a results.json's runs, a sweep's rows, a
report's claims): figures never solve.
"""
