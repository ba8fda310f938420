"""The independent judge: a path is accepted only when its motion is proven collision free
between waypoints and every waypoint keeps the limits, statics and the goal.
"""
