"""The nonlinear programs (CasADi + IPOPT): the goal-only IK and the trajectory NLP, their
variable and parameter layout, derivative assembly, compiled functions, obstacle slots and
the solver workspace that keeps built solvers between plans.
"""
