"""Helpers shared by every block: process set-up (``env``), backend-aware loops (``loops``),
argument checks at the Python boundary (``checks``). Imports nothing else of the package."""
