"""Error models of an entity's measured length: displacement, quantization, noise (seeds 000, 001)."""
