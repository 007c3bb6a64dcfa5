"""MAD-X language: grammar front end (syntax only) and interpreter (values, sequences)."""
