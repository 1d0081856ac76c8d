"""3-D objects: contact of rigid fingertips with tetrahedral objects (Section IV in 3-D)."""
