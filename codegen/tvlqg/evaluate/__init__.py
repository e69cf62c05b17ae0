"""Exact expected costs, closed-loop moments and Monte Carlo simulation of the laws."""
