"""The T2 Snake-3 controllers (follow-the-leader steering, connecting-part shift) as pure JAX."""
