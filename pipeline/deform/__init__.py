"""Contraction factors -> posed meshes, with Dr.Jit, always from rest."""
