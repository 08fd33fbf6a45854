"""The gait controller of Coros et al. 2011: parameters, gait graphs, Warp functions."""
