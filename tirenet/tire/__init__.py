"""Tire models: brush (paper eqs. 1-4), Magic Formula from ``.tir`` files, surfaces."""

from tirenet.tire import brush
from tirenet.tire.surfaces import SURFACES, Surface, get_surface, surface_names

__all__ = ["brush", "SURFACES", "Surface", "get_surface", "surface_names"]
