"""Training learned agents: the shared protocol, the feature cache and the loop behind ``navsim-lite train``.

Modules import torch inside their functions where they can, so importing the package stays cheap."""
