"""Pictures of what the rest computed, drawn and never run: the figures' style (:mod:`~mobipush.viz.style`), the
figures of each part (datasets, models, learning rounds, SAC training, planning, pushes, suites), videos of a push
(:mod:`~mobipush.viz.video`) and the live view (:mod:`~mobipush.viz.live`). Nothing below this layer draws."""
