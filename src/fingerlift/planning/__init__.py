"""Generic planning machinery that knows no object kind: the RRT, post-processing (turn removal)
and seeding. The hollow and solid pipelines plug their samplers and motion validators into it.
"""
