"""Studies built on many experiments: parameter sweeps, the iLQ-vs-NLP comparison, the
reproduction of the paper's claims and their robustness to the belief model.
"""
