"""Hand-written agents: Risk Maps with and without risk shadowing, simple references."""
