"""Hollow objects (Section III): the configuration space of a ring held by two point fingers,
exact segment certification, the least-work goal, sampling, the RRT plan and its replay.
"""
