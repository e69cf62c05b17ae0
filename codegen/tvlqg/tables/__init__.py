"""The design rounded once to the build scalar: tables feeding both the C and the golden model."""
