"""Bilevel IOC by trajectory matching (the second family of methods, next to the KKT-residual ones).

The forward optimal control problem is solved inside the loop and the weights are fitted so that
the predicted trajectories match the recorded ones (Mombaur, Truong and Laumond, "From human to
humanoid locomotion - an inverse optimal control approach", Autonomous Robots 2010), with exact
gradients of the optimal trajectory w.r.t. the weights by implicit differentiation of its KKT
system (the auxiliary control system of Jin, Wang, Yang and Mou, "Pontryagin Differentiable
Programming: an End-to-End Learning and Control Framework", NeurIPS 2020).

Modules: ``model`` (Theta(t) and dTheta/dp), ``sensitivity`` (forward solve and its exact
derivatives), ``objective`` (the trajectory-matching least squares), ``lm`` (projected
Levenberg-Marquardt), ``method`` (the :class:`Bilevel` plugin).
"""

from .method import Bilevel

__all__ = ["Bilevel"]
