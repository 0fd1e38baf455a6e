"""glTF 2.0 / GLB / VRM: the container reader, skins and meshes (``read``) and a writer (``write``)."""
