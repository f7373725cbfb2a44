"""2.5D device geometry: planar shapes, layouts with tagged ports and obstacle families, and
parametrised builders (straight channel, U-sieve trap, staggered post array)."""

from .builders import UM, post_array, sieve_trap, straight_channel
from .layout import Layout, Obstacle, Port, RefineZone
from .shapes import Circle, Difference, Ellipse, Polygon, Rectangle, Shape, Union

__all__ = [
    "UM",
    "Circle",
    "Difference",
    "Ellipse",
    "Layout",
    "Obstacle",
    "Polygon",
    "Port",
    "Rectangle",
    "RefineZone",
    "Shape",
    "Union",
    "post_array",
    "sieve_trap",
    "straight_channel",
]
