"""``tentacle show``'s pictures: stills, animations and interactive 3-D pages of a scene and
a plan.
"""
