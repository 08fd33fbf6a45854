"""Articulated-body dynamics of many dogs at once, in Warp kernels."""
