"""Controllers: Elman networks (arena), linear/MLP policies, NEAT policies, and the controller
search spaces bodies need (``modular2d``: 2D joint oscillators, ``arena``: wheeled Elman networks)."""
