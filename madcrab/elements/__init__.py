"""Element families: one small class each (parameters, linear map, tracking kick)."""

from .base import COMMON_ATTRIBUTES, ELEMENT_TYPES, Element, element_class, register

__all__ = ["COMMON_ATTRIBUTES", "ELEMENT_TYPES", "Element", "element_class", "register"]
