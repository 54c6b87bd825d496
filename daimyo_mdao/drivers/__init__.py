"""Drivers of the framework: the DAIMYO Bayesian-optimisation driver."""
