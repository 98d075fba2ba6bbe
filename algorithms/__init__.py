"""Pure algorithms of the seed paper: numpy/scipy/open3d/ompl/torch in, arrays out.

Nothing here imports ``twin`` or ``mujoco``; collision checking arrives as a callable.
"""
