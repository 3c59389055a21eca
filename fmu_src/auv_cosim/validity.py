"""Which controller messages mean that the vehicle left the control law's region of validity.

Both controllers refuse a pitch outside the law's region |cos theta| > min_cos_theta (0.5 by
default; docs/model.md#gains-and-region-of-validity), the Python FMUs
(controller_fmu/path_controller.py) and their C twins
(fmu_src/c/models/path_controller/path_controller.c) with the same words:

    input theta = -1.0635428997945653 rad: |cos theta| = 0.486 is outside the law's region
    |cos theta| > min_cos_theta = 0.5

A run stopped that way left the law's region (orchestrate.outcomes: ``left_region``): the
law was asked where its derivation does not hold, which says nothing of the numerics. A pitch
is one only within (-pi/2, pi/2): a refused theta beyond that did not cross the bound, the
state blew up within a step (e.g. k7 = 1e6 gives theta = 8242 rad at t = 0.02 s), and the
run diverged. So did one the plant refused near |cos theta| = 0 (plant_min_cos_theta): that
is the singularity of the Euler angle kinematics [1], not a law's bound.
"""

import math
import re

from . import registry

LAW_REGION = re.compile(r"input (?P<variable>theta) = (?P<value>\S+) rad: \|cos theta\| = \S+ is outside "
                        r"the law's region (?P<bound>\|cos theta\| > min_cos_theta = \S+)")


def law_region_exit(identifier, message):
    """(variable, value, bound) if ``message`` of an FMU of model identifier ``identifier``
    is a controller's refusal of a pitch outside its law's region; else None."""
    model = registry.model_of(identifier)
    if model is None or model.role != registry.CONTROLLER:
        return None
    match = LAW_REGION.search(message)
    if match is None or not abs(float(match["value"])) < math.pi / 2:
        return None
    return match["variable"], float(match["value"]), match["bound"]
