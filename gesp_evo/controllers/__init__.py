"""Controllers: open-loop oscillators (2D world), Elman networks (arena), linear/MLP policies."""
