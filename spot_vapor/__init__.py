"""spot-vapor: vegetation-aware planning for Spot with an offline-RL critic (after VAPOR, ICRA 2024).

Data flows one way: backend (driver/) -> perception/ -> planner and scorer (control/) -> safety -> backend.

Importing the package registers the Gymnasium environment SpotVapor-v0 (spot_vapor/gym/) when Gymnasium is already
imported; it never imports Gymnasium itself (about 0.2 s, paid by every command otherwise): ``import spot_vapor.gym``
or ``gymnasium.make("spot_vapor.gym:SpotVapor-v0")`` registers it in any order.
"""

import sys

__version__ = "0.1.0"

if "gymnasium" in sys.modules:
    import spot_vapor.gym  # noqa: F401  (registers SpotVapor-v0)
