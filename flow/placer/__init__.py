"""Built-in analytical placer of DREAMPlace's class (ePlace method) in PyTorch."""

from flow.placer.api import PlaceResult, place
from flow.placer.params import PlacerParams

__all__ = ["PlaceResult", "PlacerParams", "place"]
