"""Link dynamics (Lagrange-Euler and recursive) and the integrated link + motor models."""
