"""The stages of :func:`planner.case.plan_case`, one file each, in the order it calls them.

Every stage takes the one :class:`StageContext` of the call (the case, the settings, the
progress callback, the constraint hooks and what the earlier stages made) and fills it or its
:attr:`StageContext.result`:

1. :mod:`~planner.case.stages.reference` -- feasibility first: the reference optimum of the
   coupled problem (with the hooks' constraints: the generic stage, or the clearance's lazy
   one in :mod:`~planner.case.stages.clearance`), then every joint's own reference;
2. :mod:`~planner.case.stages.polynomial` -- the polynomial family (``Family.planner`` of
   :data:`planner.families.POLYNOMIAL`): per-joint optimum, synchronisation, the coupled
   optimizer's timing and its local polish; makes the :class:`PlanResult`;
3. :mod:`~planner.case.stages.baselines` -- the hand-picked timing, TOPP-RA on two paths,
   ruckig stopping at every waypoint;
4. :mod:`~planner.case.stages.jerk_limited` -- the jerk-limited family (``Family.planner`` of
   :data:`planner.families.JERK_LIMITED`);
5. :mod:`~planner.case.stages.choose` -- the family that plans and the comparison;
6. :mod:`~planner.case.stages.constraints` -- every hook's report
   (:meth:`planner.case.hooks.PlanConstraint.finish`);
7. :mod:`~planner.case.stages.dynamics` -- torques, energy and closed-loop tracking.

The ablation (:mod:`planner.case.ablation`) runs in worker processes beside stages 2-7; the
routing (OMPL via points, :mod:`planner.case.routing`) wraps the whole pipeline.
"""

from planner.case.stages.context import StageContext

__all__ = ["StageContext"]
