"""One time base for every topic of a bag.

Each source is timed by its header stamps where it has them (set, non-zero), else by its receipt times (the
recorder's clock); the choice is written to the manifest. Header stamps come from the publisher's clock:
simulated time under ``use_sim_time``, a motion-capture PC's clock, while receipt times are the recorder's. When
the sources' clocks disagree (the median of header - receipt differs between them by more than a tolerance),
they are either aligned onto the receipt clock, each header-timed source shifted by its own median offset (the
offsets reported), or refused with the topics and the disagreement named. Header stamps of 0 (a bridge that never
set them) fall back to receipt time with a warning.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mobipush.ros.bag_sources import BagError, Samples

CLOCK_CHOICES = ("align", "refuse")


@dataclass
class Timing:
    """How a bag's sources were timed.

    Attributes:
        time_bases: source -> ``header`` or ``receipt``.
        offsets: source -> seconds subtracted from its header stamps to put them on the receipt clock (only where
            the clocks disagreed and were aligned).
        warnings: what the reader should know (zero stamps).
    """

    time_bases: dict[str, str] = field(default_factory=dict)
    offsets: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def header_usable(samples: Samples, timing: Timing) -> bool:
    """True when ``samples`` can be timed by their header stamps (a warning when they are zero)."""
    header = samples.header
    if len(header) == 0 or np.all(np.isnan(header)):
        return False
    zero = np.sum(~(header > 0))
    if zero:
        timing.warnings.append(f"{samples.source}: {zero} of {len(header)} header stamps are 0 or unset; its "
                               "receipt times are used instead")
        return False
    return True


def time_sources(sources: list[Samples], clock: str = "align", tolerance: float = 0.2) -> tuple[list[np.ndarray], Timing]:
    """The times [s] of each of ``sources`` on one clock, and how they were chosen.

    Args:
        clock: ``align`` (shift disagreeing header clocks onto the receipt clock) or ``refuse`` (a
            :class:`BagError` naming the topics that disagree and by how much).
        tolerance: clocks whose offsets differ by no more than this agree [s] (transport and queueing delays
            stay well below it).
    """
    if clock not in CLOCK_CHOICES:
        raise BagError(f"clock={clock!r} must be one of {', '.join(CLOCK_CHOICES)}")
    timing = Timing()
    use_header = [header_usable(s, timing) for s in sources]
    offsets = {s.source: float(np.median(s.header - s.receipt)) if h else 0.0
               for s, h in zip(sources, use_header, strict=True)}
    for s, h in zip(sources, use_header, strict=True):
        timing.time_bases[s.source] = "header" if h else "receipt"
    spread = max(offsets.values()) - min(offsets.values()) if offsets else 0.0
    if spread <= tolerance:
        return [s.header if h else s.receipt for s, h in zip(sources, use_header, strict=True)], timing
    described = ", ".join(f"{name} {'header' if timing.time_bases[name] == 'header' else 'receipt'} "
                          f"{offset:+.3f} s" for name, offset in offsets.items())
    if clock == "refuse":
        raise BagError(f"the topics' clocks disagree by {spread:.3f} s (header - receipt time: {described}); "
                       "rerun with --clock align to put them on the recorder's clock")
    times = []
    for s, h in zip(sources, use_header, strict=True):
        if h:
            timing.offsets[s.source] = offsets[s.source]
            times.append(s.header - offsets[s.source])
        else:
            times.append(s.receipt)
    timing.warnings.append(f"the topics' clocks disagreed by {spread:.3f} s ({described}); header stamps were "
                           "shifted onto the recorder's clock")
    return times, timing
