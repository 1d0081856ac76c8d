"""The finite-element models and their statics (Section II): the ring and the plane-stress solid,
rigid-body modes, constrained solves, static condensation and the resting states on the table.

Nothing here knows about fingers, cones or planning. exact_ring.py is the geometrically exact ring
(the same discrete energy with exact kinematics) and its equilibria, exact_rest.py its rest state
on the table and exact_grasp.py its states held by two fingers on unilateral supports.
"""
