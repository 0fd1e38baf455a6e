"""Reference models: shape-conditioned autoregressive skeleton generation (docs/models.md).

Needs the ``train`` extra (``pip install rigbench[train]``: torch, safetensors).
Modules: ``config`` (sizes), ``encoder`` (shape tokens), ``density``
(learnable density interval), ``decoder`` (the generator), ``generate``
(sampling + grammar), ``data`` (shard streaming), ``train`` (the loop),
``predict`` (a trained run -> rigbench JSON predictions).
"""

from .config import CONFIGS, ModelConfig, get_config

__all__ = ["CONFIGS", "ModelConfig", "get_config"]
