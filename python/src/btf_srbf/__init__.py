"""Fitted SRBF models of bidirectional texture functions, in Python.

- :func:`read_model` reads a ``.btfm`` file (proto/model-format.md), checksum and values checked,
  and :meth:`Model.evaluate` evaluates it for arrays of texels and direction pairs with numpy, as the
  project's double-precision CPU twin does (``compute/model/model_filter.h``'s PlaneModel).
- :class:`Client` drives a ``btf-server``: upload and submit with btf-fit's options, watch the
  progress, download the model (SHA-256 checked), cancel, list; it finds the server and the token as
  ``btf-client`` does (arguments, ``$BTF_SERVER`` / ``$BTF_TOKEN``, the config file).
"""
from .client import Client, ClientError, JobFailed, ServerSettings, resolve_server_settings
from .model import Model, ModelError, Level, read_model

__all__ = ["Client", "ClientError", "JobFailed", "ServerSettings", "resolve_server_settings", "Model", "ModelError", "Level",
           "read_model"]
__version__ = "0.1.0"
