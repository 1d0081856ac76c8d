"""3-D objects: contact of rigid fingertips with tetrahedral objects (Section IV in 3-D), and
the planning of their lift (the reduced space, the least-work goal, the RRT)."""
