"""Initial guesses for the trajectory NLP: the straight line in configuration space, the
straight line pushed clear of obstacles, follow-the-leader and OMPL's sampling planners.
"""
