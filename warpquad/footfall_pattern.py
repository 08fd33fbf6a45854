"""Which gait a footfall pattern is: walk, trot, pace, canter, transverse or rotary gallop.

A gait cycle's timing (each foot's touch-down phase after the left hind's, in cycles, and
its duty factor) names its gait by the rules of Hildebrand's gait analysis (Hildebrand
1965, Science 150:701-708, symmetrical gaits; 1977, Am Zool 17:21-31, asymmetrical
ones), reduced to the six gaits warpquad runs and the two asymmetric ones it does not:

- **Symmetric** (the hind feet land half a cycle apart, and so do the fore feet, within
  SYMMETRY_TOL): the limb phase, how far after its hind foot a fore foot lands
  (the circular mean of LF - LH and RF - RH), names the gait: 0 a pace (lateral pairs
  together), 1/2 a trot (diagonal pairs together), 1/4 or 3/4 a walk (four even beats),
  the nearest one winning. A walk needs a walking duty factor (mean >= WALK_MIN_DUTY:
  always two or more feet down); a running gait with a limb phase near 1/4 is a trot
  whose fore feet land early, or a pace whose fore feet land late.
- **Asymmetric** (otherwise): in each pair the foot that lands second leads. A canter
  is three beats: the leading hind lands with the trailing fore (within CANTER_TOL; a
  diagonal pair in the transverse canter, a lateral one in the rotary canter dogs
  favour). Otherwise a gallop: transverse where the leading hind and fore are on the
  same side, rotary where they are on opposite sides. Hinds and fores each landing
  together (within BOUND_TOL) are a bound, the hinds alone a half-bound.

Used where a clip window is made a gait's reference (`warpquad reference`: a window
that is another gait's is refused) and in the comparison with the real dog (which names
both dogs' patterns). Phases are in cycles, duty factors a fraction of the cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .constants import LEGS
from .trajectory import phase_distance, phase_mean

# The hind (fore) pair of a symmetric gait lands this close to half a cycle apart
# [cycles]. The references' symmetric gaits: the trot's hinds 0.515 and fores 0.546 apart,
# the pace's 0.462 and 0.538; the gallops' 0.1, the canter's 0.3.
SYMMETRY_TOL = 0.1
# A canter's leading hind and trailing fore land this close [cycles]: its middle beat.
# The sim's canter lands them together (0 apart); the run clip's (dog_run00) leading hind
# lands 0.11-0.21 of a cycle before its trailing fore, in every cycle: four beats, a gallop.
CANTER_TOL = 0.1
# A bound's pair lands this close [cycles]; the gallops' pairs land about 0.1 apart
# (scenes/reference: Hildebrand 1977; Walter & Carrier 2007).
BOUND_TOL = 0.05
# A walk keeps two or more feet down: its mean duty factor is at least a half.
WALK_MIN_DUTY = 0.5


@dataclass(frozen=True)
class FootfallPattern:
    """A footfall pattern's gait (one of the six gaits' names, warpquad.control.gait.GAITS,
    or "bound", "half_bound") and its figures."""

    gait: str
    symmetric: bool
    limb_phase: float | None  # symmetric: fore foot after its hind foot [cycles]
    lead_hind: str | None  # asymmetric: "left" or "right", the hind that lands second
    lead_fore: str | None  # ... and the fore that lands second
    footfall_phase: tuple  # (LF, RF, LH, RH) after LH [cycles]
    duty_factor: tuple  # (LF, RF, LH, RH)

    @property
    def name(self) -> str:
        """The gait in words: "rotary gallop"."""
        return self.gait.replace("_", " ")

    @property
    def detail(self) -> str:
        """Its limb phase (symmetric) or leads (a canter or gallop): "leading hind left,
        fore right"; "" for a bound."""
        if self.symmetric:
            return f"limb phase {self.limb_phase:.2f}"
        if self.lead_hind is None:
            return ""
        return f"leading hind {self.lead_hind}, fore {self.lead_fore}"

    @property
    def label(self) -> str:
        """name (detail): "rotary gallop (leading hind left, fore right)"."""
        return f"{self.name} ({self.detail})" if self.detail else self.name

    def describe(self) -> str:
        """The timing it was named from, in one phrase."""
        ph = ", ".join(f"{leg} {x:.2f}" for leg, x in zip(LEGS, self.footfall_phase) if leg != "LH")
        return f"{ph} of the cycle after LH; duty {np.mean(self.duty_factor):.2f}"


def classify(footfall_phase, duty_factor) -> FootfallPattern:
    """The gait of a cycle's footfalls: footfall_phase (4,) LF, RF, LH, RH touch-down
    phases [cycles] (any origin: taken relative to LH), duty_factor (4,) [-]. Raises
    ValueError where a value is missing (nan) or the shapes are wrong."""
    ph = np.asarray(footfall_phase, dtype=float).reshape(-1)
    duty = np.asarray(duty_factor, dtype=float).reshape(-1)
    if ph.shape != (4,) or duty.shape != (4,):
        raise ValueError(
            f"footfall phases and duty factors need 4 values each (LF, RF, LH, RH), got {ph.size} and {duty.size}"
        )
    if not (np.all(np.isfinite(ph)) and np.all(np.isfinite(duty))):
        raise ValueError("a footfall phase or duty factor is missing (nan): a foot made no footfall in the cycle")
    lf, rf, lh, rh = (ph - ph[2]) % 1.0
    common = dict(footfall_phase=tuple(float(x) for x in (lf, rf, lh, rh)), duty_factor=tuple(float(x) for x in duty))
    hind = (rh - lh) % 1.0  # RH after LH [cycles]
    fore = (rf - lf) % 1.0  # RF after LF
    if phase_distance(hind, 0.5) <= SYMMETRY_TOL and phase_distance(fore, 0.5) <= SYMMETRY_TOL:
        limb = float(phase_mean([lf - lh, rf - rh]))
        ideals = {"pace": (0.0,), "trot": (0.5,)}
        if float(np.mean(duty)) >= WALK_MIN_DUTY:
            ideals["walk"] = (0.25, 0.75)
        gait = min(ideals, key=lambda g: min(float(phase_distance(limb, x)) for x in ideals[g]))
        return FootfallPattern(gait, True, limb, None, None, **common)
    hinds_together = phase_distance(hind, 0.0) <= BOUND_TOL
    fores_together = phase_distance(fore, 0.0) <= BOUND_TOL
    if hinds_together and fores_together:
        return FootfallPattern("bound", False, None, None, None, **common)
    if hinds_together:
        return FootfallPattern("half_bound", False, None, None, None, **common)
    # the second of each pair leads: RH leads where it lands less than half a cycle after LH
    lead_hind, t_lead_hind = ("right", rh) if hind < 0.5 else ("left", lh)
    lead_fore, t_trail_fore = ("right", lf) if fore < 0.5 else ("left", rf)
    if phase_distance(t_lead_hind, t_trail_fore) <= CANTER_TOL:
        gait = "canter"
    else:
        gait = "transverse_gallop" if lead_hind == lead_fore else "rotary_gallop"
    return FootfallPattern(gait, False, None, lead_hind, lead_fore, **common)
