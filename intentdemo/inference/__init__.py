"""Inferring the learners' estimate dynamics from observed play: observations and the
maximum-likelihood fit of the estimator parameters.
"""
