"""``ContextAdaptingMPPI``: pushing MPPI that infers the object's mass and friction during the push.

It plans with a contextual ensemble (:mod:`mobipush.models.context`) conditioned on its current estimate of
the object's context, starting from a prior (the object's nominal spec). After every step it records the
transition it saw, and every ``every`` steps re-scores the candidate contexts on the latest transitions; when
the best one changes it swaps the conditioned model into the planner (:meth:`PushingMPPI.set_model`). A
rescoring costs one batched forward pass of ``candidates x window`` rows (108 x 40 by default: 34 ms on one
core of this shared 2-core CPU while other jobs ran, for a 3 x 4 x 128 ensemble), once every ``every`` steps
(0.5 s), so it fits the 10 Hz loop beside the plan.
"""

from __future__ import annotations

import numpy as np

from mobipush.control.pushing import PushingMPPI
from mobipush.models.context import CONTEXT_FEATURES, ContextEstimator, condition


class ContextAdaptingMPPI:
    """A :class:`~mobipush.core.Controller` around a :class:`PushingMPPI` and a :class:`ContextEstimator`.

    Args:
        controller: the MPPI, planning with the contextual ``model`` conditioned on ``prior``.
        model: the contextual ensemble.
        estimator: scores candidate contexts (its prior is where each push starts).
        prior: the context ``(5,)`` each push starts from.
        every: re-estimate after this many new transitions.
    """

    takes_heading = True  # the goal goes to the MPPI as it is

    def __init__(self, controller: PushingMPPI, model, estimator: ContextEstimator, prior: np.ndarray, every: int = 5):
        self.controller = controller
        self.contextual = model
        self.estimator = estimator
        self.prior = np.asarray(prior, dtype=float)
        self.every = int(every)
        self.context = self.prior.copy()
        self.history: list[tuple[float, np.ndarray]] = []
        self._previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # robot, object, command
        self._since = 0

    @property
    def diagnostics(self):
        return self.controller.diagnostics

    @property
    def last_warning(self) -> str | None:
        return self.controller.last_warning

    @property
    def limits(self):
        return self.controller.limits

    @property
    def corridor(self):
        return self.controller.corridor

    def planned_path(self) -> np.ndarray | None:
        return self.controller.planned_path()

    def sampled_object_paths(self, count: int) -> np.ndarray | None:
        return self.controller.sampled_object_paths(count)

    def plan_summary(self) -> dict[str, float]:
        return self.controller.plan_summary()

    def settings(self) -> dict:
        return self.controller.settings()

    def reset(self, seed: int | None = None) -> None:
        """A new push: back to the prior, with no transitions."""
        self.controller.reset(seed)
        self.estimator.reset()
        self._previous = None
        self._since = 0
        self.history = []
        self._use(self.prior, 0.0)

    def episode_report(self) -> dict:
        """What this push inferred: the final ``context`` by feature name (:data:`CONTEXT_FEATURES`), the
        ``prior`` it started from, and each change as ``[time s, mass kg, friction]``; and the MPPI's ``cost_shares``."""
        names = list(CONTEXT_FEATURES)
        mass, friction = names.index("mass"), names.index("friction")
        return {**self.controller.episode_report(), "context": dict(zip(names, map(float, self.context))),
                "prior": dict(zip(names, map(float, self.prior))),
                "updates": [[round(t, 3), float(c[mass]), float(c[friction])] for t, c in self.history[1:]]}

    def _use(self, context: np.ndarray, time: float) -> None:
        self.context = np.asarray(context, dtype=float).copy()
        self.controller.set_model(condition(self.contextual, self.context))
        self.history.append((time, self.context.copy()))

    def act(self, state, goal) -> np.ndarray:
        """Learn from the last transition (while in contact: the model knows only pushes), maybe re-estimate the
        context, then plan as :class:`PushingMPPI`."""
        robot, obj = np.asarray(state.robot, dtype=float), np.asarray(state.object, dtype=float)
        if self._previous is not None:
            self.estimator.observe(*self._previous, obj)
            self._since += 1
        self._previous = None
        if self._since >= self.every:
            self._since = 0
            best, _ = self.estimator.estimate()
            if not np.array_equal(best, self.context):
                self._use(best, float(getattr(state, "time", 0.0)))
        command = self.controller.act(state, goal)
        if bool(getattr(state, "in_contact", True)):
            self._previous = (robot, obj, np.asarray(command, dtype=float).copy())
        return command
