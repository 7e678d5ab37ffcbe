"""The core: the knowledge face and parser, the runtime, the execution engines, campaigns.
Faces (``cli``, ``server``) import it; it imports no face (tests/test_layers.py)."""
