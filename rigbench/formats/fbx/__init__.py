"""FBX binary and ASCII (6100-7700): rigbench's own reader (``read``) and an FBX 7400 writer (``write``)."""
