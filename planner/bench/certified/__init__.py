"""Certified problem families for the benchmark: problems whose feasible instances come with
a witness path, accepted both by the planner's judge and by an independent check
(:mod:`planner.bench.certified.check`, written without the planner's or ``kinematics``'
code)."""
