"""Solid objects (Section IV): rounded fingertips in event-driven stick/slip area contact, the
(s, l) configuration space, the goal estimate and the planning loop.
"""
