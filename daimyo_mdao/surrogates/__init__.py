"""Surrogates: kriging export, GP classifier, acquisition functions."""
