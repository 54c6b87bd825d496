"""The XDSM's trajectory blocks: the low-fidelity model, its flat maps, missions, BCs and OCP.

``lf_model`` (phi-theory forces and rigid-body dynamics), ``flat_maps`` and
``flat_casadi`` (the differential flatness of Appendix A, numpy and CasADi),
``missions`` (the mission specifications), ``boundary_conditions`` (the pre-problem,
Eq. bc), ``bspline``, ``ocp_comps``, ``initial_guess`` and ``mission_groups`` (the
B-spline OCP), ``reference`` (the reference trajectory every block passes on),
``analytic`` (references from analytic flat outputs) and ``solve`` (plain-Python
entry points).
"""
