"""Settings of the NLPs: the trajectory cost's weights and the solvers' options."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any


def _environment_flag(name: str) -> bool:
    """A default that is on unless the environment variable ``name`` is ``0``."""
    return os.environ.get(name, "1") != "0"


@dataclass(frozen=True)
class CostWeights:
    """Weights of the trajectory cost (see :mod:`planner.nlp.trajectory`); dimensionless."""

    path: float = 1.0
    smooth: float = 0.5
    tip: float = 1.0
    cable: float = 1.0


@dataclass(frozen=True)
class EarlyStop:
    """A trajectory solve ends at the first iterate that keeps every row to
    ``feasibility`` (in the rows' own units: metres for clearance, scaled forces for
    statics) and whose cost fell by at most ``stall`` of its size over the last ``window``
    iterations. A motion planner needs a verified path, not the last per cent of its cost:
    the tail of IPOPT's convergence to ``tol`` is a third of a detour's iterations."""

    stall: float = 0.2
    window: int = 2
    feasibility: float = 1e-6


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT settings shared by every solve (IPOPT's own option names and units)."""

    tol: float = 1e-5
    constr_viol_tol: float = 1e-7
    max_iter: int = 300
    mu_strategy: str = "adaptive"
    #: the largest Hessian regularisation IPOPT's inertia correction tries before it gives
    #: up on an iteration (IPOPT's default 1e20): past ~1e8 it only takes tiny steps, and
    #: each further trial is a factorisation that no iteration callback interrupts (one
    #: such iteration of a wrap NLP took 9 s)
    max_hessian_perturbation: float = 1e8
    hessian_approximation: str = "exact"
    #: MUMPS's column permutation and scaling of the KKT matrix before factorising
    #: (IPOPT's ``mumps_permuting_scaling``; IPOPT's default 7 chooses automatically, 0
    #: turns it off): the NLPs' KKT matrices are well scaled already, and without it each
    #: factorisation costs about a third less (``benchmarks/results/HISTORY.md``)
    mumps_permuting_scaling: int = 0
    #: when a trajectory solve ends before IPOPT converges (None: never); the pipeline
    #: judges that path and resumes the solve from it when verify rejects it
    #: (:mod:`planner.pipeline`)
    early_stop: EarlyStop | None = field(default_factory=lambda: EarlyStop())
    #: the trajectory NLP's constraint Jacobian and Lagrangian Hessian assembled from
    #: per-configuration blocks (:mod:`planner.nlp.assembly`) instead of CasADi's whole-graph
    #: derivatives (same values, a fraction of the cost)
    assembled_derivatives: bool = True
    #: a reach IK without a tip direction is tried first with a Gauss-Newton SQP
    #: (``sqpmethod`` + ``daqp``), then IPOPT where that fails (:mod:`planner.nlp.ik`)
    gauss_newton_ik: bool = True
    #: iterations of the Gauss-Newton SQP, at most
    gauss_newton_iter: int = 40
    #: the SQP's dual-infeasibility tolerance (``sqpmethod``'s ``tol_du``; the objective is
    #: in units of the goal tolerance squared, and every goal is judged by ``verify``, so a
    #: loose tolerance costs no accuracy that matters and saves iterations)
    gauss_newton_tol: float = 1e-2
    #: the SQP's line search: at most this many backtracking steps (``max_iter_ls``), each
    #: shrinking the step by ``gauss_newton_beta``. CasADi's defaults (3, 0.8) often end the
    #: search unsatisfied far from the goal, which costs iterations and fallbacks to IPOPT.
    gauss_newton_line_search: int = 8
    gauss_newton_beta: float = 0.6
    #: the assembled derivative blocks of the trajectory NLP and the Gauss-Newton SQP's
    #: functions compiled with the C compiler and cached on disk (:mod:`planner.nlp.compiled`):
    #: several times faster per evaluation, at the price of a long compile on the first
    #: build of a problem structure (off by default: a library does not start compilers
    #: unasked)
    compile_derivatives: bool = False
    #: where a problem structure (:mod:`planner.nlp.structure`) is not compiled yet, a
    #: detached low-priority process compiles it while plans use the virtual machine.
    #: Default: on, unless the environment variable ``TENTACLE_BACKGROUND_COMPILE`` is
    #: ``0``.
    background_compile: bool = field(
        default_factory=lambda: _environment_flag("TENTACLE_BACKGROUND_COMPILE"))
    #: structures already compiled in the cache are loaded (no build, machine code).
    #: Default: on, unless ``TENTACLE_LOAD_COMPILED`` is ``0``. Either compile option
    #: loads them as well.
    load_compiled: bool = field(
        default_factory=lambda: _environment_flag("TENTACLE_LOAD_COMPILED"))
    #: where compiled blocks, and in its ``convex`` folder meshes' convex pieces
    #: (:func:`planner.nlp.keys.piece_store`), are kept; None:
    #: :func:`planner.nlp.compiled.cache_dir`
    cache_dir: str | None = None
    #: obstacle slots per backbone sample of the trajectory NLP (:mod:`planner.nlp.slots`): the
    #: primitives nearest each sample of the guess. Fewer slots make smaller NLPs that miss more
    #: obstacles a path moves towards; more make each iteration dearer.
    obstacle_slots: int = 3
    #: obstacle slots per backbone sample of the IK: the primitives nearest each sample
    #: where a solve starts, taken again at its solution while it comes near another. One
    #: IK then serves every scene of a robot with more primitives than slots, instead of a
    #: build per scene (its rows' kinds are the scene's); 0: every obstacle its own rows.
    ik_slots: int = 4

    @property
    def uses_cache(self) -> bool:
        """Whether builds read compiled structures from the cache (any of the three
        compile options)."""
        return self.compile_derivatives or self.background_compile or self.load_compiled

    def ipopt(self) -> dict[str, Any]:
        """The ``nlpsol`` options of an IPOPT solver with these settings (silent)."""
        return {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.tol": self.tol, "ipopt.constr_viol_tol": self.constr_viol_tol,
                "ipopt.acceptable_tol": 1e-3, "ipopt.max_iter": self.max_iter,
                "ipopt.mu_strategy": self.mu_strategy,
                "ipopt.max_hessian_perturbation": self.max_hessian_perturbation,
                "ipopt.hessian_approximation": self.hessian_approximation,
                "ipopt.mumps_permuting_scaling": self.mumps_permuting_scaling,
                "error_on_fail": False, "verbose_init": False, "calc_lam_p": False,
                "no_nlp_grad": True}
