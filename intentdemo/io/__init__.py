"""Files and services every layer may use: errors, logging, the shipped catalog, atomic output
folders, provenance, memory estimates, named arrays and the results.json format.
"""
