"""fingerlift: plan two-finger movements that lift a deformable 2D object off a table.

The method is that of "Planning Finger Movements to Lift up Deformable 2D Objects":
linear-elastic FEM objects (hollow rings or solid plane-stress meshes) resting on a table
under gravity, a configuration space of finger displacements bounded by friction cones,
the least-work lift-off goal, a modified RRT and a quasi-static replay.

>>> import fingerlift as fl
>>> scenario = fl.load_scenario("examples/ellipse_hollow.toml")   # doctest: +SKIP
>>> result = fl.plan(scenario)                                     # doctest: +SKIP
"""

from .constants import VERSION
from .errors import FingerliftError, ScenarioError
from .plan import plan  # noqa: E402  (after the scenario: plan imports the mechanics)
from .scenario import Scenario, load_scenario

__all__ = ["FingerliftError", "ScenarioError", "Scenario", "load_scenario", "plan"]
__version__ = VERSION
