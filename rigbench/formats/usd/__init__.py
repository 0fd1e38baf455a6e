"""USD (usda, usdc, usdz) through ``pxr.UsdSkel``: reader (``read``, ``rig``) and writer (``write``)."""
