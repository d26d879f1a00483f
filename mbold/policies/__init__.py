"""Controllers that act without a model: reference controllers and learned policies."""
