"""One experiment: the YAML config, the demonstration solve, closed-loop simulation of the
interaction models, learner models, metrics, self-verification and the run pipeline.
"""
