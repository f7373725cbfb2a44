"""2.5D device geometry: planar shapes, layouts with tagged ports and obstacle families, and
parametrised builders (straight channel, U-sieve trap, staggered post array)."""

from .builders import (
    UM,
    PostArrayParams,
    SieveTrapParams,
    StraightChannelParams,
    post_array,
    sieve_trap,
    straight_channel,
)
from .layout import BuilderParams, Layout, Obstacle, Port, RefineZone
from .shapes import Circle, Difference, Ellipse, Polygon, Rectangle, Shape, Union

__all__ = [
    "UM",
    "BuilderParams",
    "Circle",
    "Difference",
    "Ellipse",
    "Layout",
    "Obstacle",
    "Polygon",
    "Port",
    "PostArrayParams",
    "Rectangle",
    "RefineZone",
    "Shape",
    "SieveTrapParams",
    "StraightChannelParams",
    "Union",
    "post_array",
    "sieve_trap",
    "straight_channel",
]
